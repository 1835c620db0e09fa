"""A secured fleet's folder (`tidemark secure init`) and its checks before a run (issue 19)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from deploy.cli import main
from deploy.secure_certs import common_name
from deploy.secure_dir import check_covers, init_folder
from deploy.secure_rules import access_control, grants
from tidemark.secure_folder import SecureFolderError, password, read_identity

CONVOY3 = Path(__file__).resolve().parents[1] / "deploy" / "scenarios" / "convoy3.toml"


def test_the_folder_names_what_it_was_made_for_and_refuses_another_fleet_or_car(tmp_path):
    folder = tmp_path / "s"
    identity = init_folder(folder, "convoy3", [3, 1, 2])
    assert identity.car_ids == (1, 2, 3)
    assert read_identity(folder) == identity
    check_covers(folder, "convoy3", [1, 2, 3])
    with pytest.raises(SecureFolderError, match=r"fleet.json: fleet: made for 'convoy3'"):
        check_covers(folder, "other", [1])
    with pytest.raises(SecureFolderError, match=r"fleet.json: car_ids: no identity for car 4"):
        check_covers(folder, "convoy3", [1, 4])
    passwords = {u: password(folder, u) for u in identity.users}
    assert len(set(passwords.values())) == len(passwords)
    lines = (folder / "router" / "passwords.txt").read_text().splitlines()
    assert sorted(lines) == sorted(f"{u}:{p}" for u, p in passwords.items())


def test_a_folder_that_is_not_one_is_named(tmp_path):
    with pytest.raises(SecureFolderError, match=r"fleet.json: no security folder here"):
        read_identity(tmp_path)
    (tmp_path / "fleet.json").write_text("{}")
    with pytest.raises(SecureFolderError, match=r"fleet.json: expected fleet, car_ids and users"):
        read_identity(tmp_path)


def test_run_refuses_a_folder_of_another_fleet_before_it_starts_anything(tmp_path, capsys):
    folder = tmp_path / "s"
    init_folder(folder, "someone-else", [1, 2, 3])
    out = tmp_path / "run"
    code = main(["run", str(CONVOY3), "--secure", str(folder), "--out", str(out)])
    assert code == 2
    err = capsys.readouterr().err
    assert "--secure:" in err and "fleet.json: fleet" in err and "'convoy3'" in err
    assert not out.exists()


def test_the_rules_deny_by_default_and_give_car_2_nothing_of_car_1():
    rules = access_control("f", [1, 2])
    assert rules["default_permission"] == "deny"
    assert {r["permission"] for r in rules["rules"]} == {"allow"}
    json.dumps(rules)  # what the router reads
    car2_puts = [g.key for g in grants("car-2", "f", [1, 2]) if g.action == "publish"]
    assert car2_puts and all(k.startswith("tidemark/f/car/2/") for k in car2_puts)
    with pytest.raises(ValueError, match="no part of fleet 'f' is called 'car-3'"):
        grants("car-3", "f", [1, 2])


def test_init_writes_nothing_on_a_bad_fleet_name_or_into_a_folder_in_use(tmp_path):
    with pytest.raises(SecureFolderError, match="fleet"):
        init_folder(tmp_path / "s", "bad/name", [1])
    assert list(tmp_path.iterdir()) == []  # no half-made folder, no draft, no secret
    used = tmp_path / "used"
    used.mkdir()
    (used / "notes.txt").write_text("mine")
    with pytest.raises(SecureFolderError, match="already here and not empty"):
        init_folder(used, "f", [1])
    assert sorted(p.name for p in tmp_path.iterdir()) == ["used"]
    assert (used / "notes.txt").read_text() == "mine"
    empty = tmp_path / "empty"
    empty.mkdir()
    init_folder(empty, "f", [1])  # an empty folder is taken
    assert password(empty, "car-1")


def test_a_secret_others_may_read_or_one_missing_is_refused_before_a_run(tmp_path):
    folder = tmp_path / "s"
    init_folder(folder, "f", [1, 2])
    check_covers(folder, "f", [1, 2], ["world", "station", "router"])
    secret = folder / "parts" / "car-2.password"
    secret.chmod(0o644)
    with pytest.raises(SecureFolderError, match=r"car-2.password: others than its owner"):
        password(folder, "car-2")
    secret.unlink()
    with pytest.raises(SecureFolderError, match=r"car-2.password: no password for part 'car-2'"):
        check_covers(folder, "f", [1, 2], ["world"])
    (folder / "router" / "access.json5").unlink()
    with pytest.raises(SecureFolderError, match=r"access.json5: missing"):
        check_covers(folder, "f", [1], ["world"])


def test_each_part_holds_a_certificate_of_the_fleets_own_ca_in_its_name(tmp_path):
    from cryptography import x509

    folder = tmp_path / "s"
    identity = init_folder(folder, "f", [1])
    authority = x509.load_pem_x509_certificate((folder / "ca.pem").read_bytes())
    for user in identity.users:
        pem = (folder / "parts" / f"{user}.pem").read_bytes()
        assert common_name(pem) == user
        x509.load_pem_x509_certificate(pem).verify_directly_issued_by(authority)
        assert (folder / "parts" / f"{user}.key").stat().st_mode & 0o077 == 0
    router = x509.load_pem_x509_certificate((folder / "parts" / "router.pem").read_bytes())
    names = router.extensions.get_extension_for_class(x509.SubjectAlternativeName).value
    assert "localhost" in names.get_values_for_type(x509.DNSName)
    assert [str(a) for a in names.get_values_for_type(x509.IPAddress)] == ["127.0.0.1", "::1"]
    keys_kept = {k.relative_to(folder).as_posix() for k in folder.rglob("*.key")}
    assert keys_kept == {f"parts/{u}.key" for u in identity.users}  # not the CA's
