"""The hosts file of `tidemark run --hosts` (deploy/hosts.py): where each part runs, the routers
that joins the hosts, and one-line errors naming the file and the key."""

from __future__ import annotations

from pathlib import Path

import pytest

from deploy import cli
from deploy.hosts import HostsError, load_hosts, placement, router_seats

SCENARIO = str(Path(__file__).parents[1] / "deploy" / "scenarios" / "convoy3.toml")

TWO_HOSTS = """
[[hosts]]
name = "base"
address = "10.0.0.1"
parts = ["world", "station"]

[[hosts]]
name = "cars"
address = "10.0.0.2"
port = 7500
launch = ["ssh", "-tt", "pi@10.0.0.2"]
command = ["/opt/tidemark/bin/python", "-m", "deploy.cli"]
parts = ["car/2", "cars"]
"""


def write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "hosts.toml"
    path.write_text(text)
    return path


def test_every_part_is_placed_and_cars_takes_the_cars_no_host_names(tmp_path):
    plan = load_hosts(write(tmp_path, TWO_HOSTS))
    where = {part: host.name for part, host in placement(plan, [1, 2, 3]).items()}
    assert where == {
        "world": "base",
        "station": "base",
        "car/1": "cars",
        "car/2": "cars",
        "car/3": "cars",
    }
    assert plan.hub.name == "base" and plan.hosts[0].local and not plan.hosts[1].local


def test_the_hub_listens_on_its_address_and_every_other_router_dials_it(tmp_path):
    plan = load_hosts(write(tmp_path, TWO_HOSTS))
    hub, cars = router_seats(plan)
    assert (hub.name, hub.port, hub.parts_connect) == ("router-base", 7447, "tcp/127.0.0.1:7447")
    assert hub.options == (
        "--listen",
        "tcp/127.0.0.1:7447",
        "--listen",
        "tcp/10.0.0.1:7447",
        "--allow-non-loopback",
    )
    assert cars.options == (
        "--listen",
        "tcp/127.0.0.1:7500",
        "--connect",
        "tcp/10.0.0.1:7447",
        "--allow-non-loopback",
    )
    assert cars.host.launch == ["ssh", "-tt", "pi@10.0.0.2"]


def test_an_ipv6_hub_is_dialled_in_brackets(tmp_path):
    text = TWO_HOSTS.replace('"10.0.0.1"', '"fd00::1"')
    _, cars = router_seats(load_hosts(write(tmp_path, text)))
    assert cars.options[3] == "tcp/[fd00::1]:7447"


@pytest.mark.parametrize(
    ("change", "key", "words"),
    [
        (('name = "cars"', 'name = "base"'), "hosts", "unique host names"),
        (('address = "10.0.0.2"', 'address = "tcp/10.0.0.2:7447"'), "hosts[1].address", "no port"),
        (("port = 7500", "port = 0"), "hosts[1].port", ">= 1"),
        (('"car/2", "cars"', '"car/two"'), "hosts[1].parts", "car/<id>"),
        (("port = 7500", "colour = 1"), "hosts[1].colour", "unknown key"),
        (('port = 7500\nlaunch = ["ssh", "-tt", "pi@10.0.0.2"]', ""), "hosts", "port of its own"),
    ],
)
def test_a_hosts_file_that_cannot_be_used_says_the_file_and_the_key(tmp_path, change, key, words):
    path = write(tmp_path, TWO_HOSTS.replace(*change))
    with pytest.raises(HostsError) as raised:
        load_hosts(path)
    assert raised.value.key == key, raised.value
    assert words in raised.value.problem
    assert str(raised.value).startswith(f"{path}: {key}: ")


@pytest.mark.parametrize(
    ("change", "key", "words"),
    [
        (('"car/2", "cars"', '"car/7", "cars"'), "hosts[1].parts[0]", "a car of the scenario"),
        (('"car/2", "cars"', '"car/2", "car/2"'), "hosts[1].parts[1]", "on host 'cars' already"),
        (('["world", "station"]', '["world", "cars"]'), "hosts[1].parts[1]", "'base' already"),
        (('["world", "station"]', '["world"]'), "hosts", "none for station"),
        (('"car/2", "cars"', '"car/2"'), "hosts", "none for car/1, car/3"),
    ],
)
def test_a_plan_that_leaves_a_part_out_or_places_it_twice_is_refused(tmp_path, change, key, words):
    plan = load_hosts(write(tmp_path, TWO_HOSTS.replace(*change)))
    with pytest.raises(HostsError) as raised:
        placement(plan, [1, 2, 3])
    assert (raised.value.key, words in raised.value.problem) == (key, True), raised.value


def test_a_missing_or_broken_file_is_one_line(tmp_path):
    with pytest.raises(HostsError, match="no such file"):
        load_hosts(tmp_path / "nowhere.toml")
    with pytest.raises(HostsError, match="cannot read the hosts file"):
        load_hosts(write(tmp_path, "[[hosts]\n"))


@pytest.mark.parametrize(
    ("extra", "words"),
    [
        (["--in-process"], "cannot be --in-process"),
        (["--zenoh-port", "7600"], "port = ..."),
        ([], "none for car/1, car/3"),
    ],
)
def test_run_refuses_hosts_it_cannot_use_with_exit_2(tmp_path, capsys, extra, words):
    path = write(tmp_path, TWO_HOSTS.replace('"car/2", "cars"', '"car/2"'))
    argv = ["run", SCENARIO, "--hosts", str(path), "--out", str(tmp_path / "run"), *extra]
    assert cli.main(argv) == cli.EXIT_USAGE
    err = capsys.readouterr().err
    assert words in err and len(err.strip().splitlines()) == 1, err
    assert not (tmp_path / "run").exists()


def test_a_secured_run_across_hosts_needs_routers_certified_for_the_hubs_address(tmp_path, capsys):
    hosts = str(write(tmp_path, TWO_HOSTS))
    for router_host, words in ((None, "--router-host 10.0.0.1"), ("10.0.0.9", "10.0.0.1")):
        folder = tmp_path / f"secure-{router_host}"
        init = ["secure", "init", str(folder), SCENARIO, "--fleet", "f"]
        assert cli.main(init + (["--router-host", router_host] if router_host else [])) == 0
        capsys.readouterr()
        argv = ["run", SCENARIO, "--fleet", "f", "--hosts", hosts, "--secure", str(folder)]
        assert cli.main([*argv, "--out", str(tmp_path / "run")]) == cli.EXIT_USAGE
        err = capsys.readouterr().err
        assert "does not name the hub's address" in err and words in err, err
