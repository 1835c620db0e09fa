"""The runs behind the paper's figures: which scenario file, which figure, what the paper says.

Each case is a seeded scenario of `deploy/scenarios/`; the figures command runs it in process
for its `duration_s` times a duration scale. The paper (Joshi et al., ACC 2009) reports no
numbers for any of these runs, only what the plots show; `paper_reports` quotes it.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

SCENARIO_DIR = Path(__file__).resolve().parents[1] / "scenarios"


@dataclass(frozen=True)
class Case:
    """One run of the figures, and the figure(s) drawn from it."""

    key: str
    """Short name of the run, also its output folder under `runs/`."""
    scenario_file: str
    """File name in deploy/scenarios/."""
    figures: tuple[int, ...]
    """The paper's figure numbers drawn from this run."""
    label: str
    """Controller, filter and speed in words, for titles and tables."""
    paper_reports: str
    """What the paper says of this case (quoted or closely paraphrased, with its figure)."""

    @property
    def scenario_path(self) -> Path:
        return SCENARIO_DIR / self.scenario_file


FIG6 = Case(
    key="fig06",
    scenario_file="fig6_improved_raw_030.toml",
    figures=(6,),
    label="improved law (eq. 2), raw samples, 0.30 m/s",
    paper_reports=(
        'Fig. 6: "a reasonable job of following the boundary yet veers off occasionally due '
        'to false positives"'
    ),
)
FIG7 = Case(
    key="fig07",
    scenario_file="fig7_improved_prefilter_030.toml",
    figures=(7,),
    label="improved law (eq. 2), pre-filter (eqs. 5–6), 0.30 m/s",
    paper_reports=(
        'Fig. 7: "successful following of the boundary"; §VI: the pre-filter with the CUSUM '
        'and the time-dependent law "was the most reliable method"'
    ),
)
FIG8 = Case(
    key="fig08",
    scenario_file="fig8_bangbang_raw_048.toml",
    figures=(8,),
    label="bang-bang law (eq. 1), raw samples, 0.48 m/s",
    paper_reports=(
        'Fig. 8: "successful following of the boundary"; the faster speed shows "larger '
        'departures from the boundary"'
    ),
)
FIG9 = Case(
    key="fig09",
    scenario_file="fig9_improved_raw_048.toml",
    figures=(9,),
    label="improved law (eq. 2), raw samples, 0.48 m/s",
    paper_reports=(
        'Fig. 9: "successful following of the boundary"; the faster speed shows "larger '
        'departures from the boundary"'
    ),
)
CONVOY = Case(
    key="convoy3",
    scenario_file="convoy3.toml",
    figures=(10, 11),
    label="three cars, improved law, pre-filter, convoy law (eq. 7)",
    paper_reports=(
        'Figs. 10–11: "three cars maintaining a convoy while tracking the boundary", '
        "snapshots 24 s apart and each car's path"
    ),
)

PATH_CASES = (FIG6, FIG7, FIG8, FIG9)
"""The single-car cases of Figs. 6–9, in figure order."""
CASES = (*PATH_CASES, CONVOY)
"""Every run the figures need."""
SENSOR_CASE = FIG6
"""The run whose raw samples Figs. 3–5 analyse: the CUSUM that steered it saw raw samples, so
Fig. 4 shows the decisions the car acted on; Fig. 5 replays the same samples pre-filtered."""
REFERENCE_CASE = FIG7
"""The paper's most reliable configuration, which the faster cases are compared with."""
SNAPSHOT_INTERVAL_S = 24.0
"""Time between the convoy snapshots of Fig. 10 [s] (scaled with the runs' durations)."""
