"""The paper's reported numbers for Tables 1 and 2 (mean (± std over seeds)), keyed like our suites,
so a run can be printed beside them. ``None``: the paper reports "-" (time not measured at low
success rates)."""

from typing import Any

Cell = tuple[float, float]  # mean, std

_T1_SETTINGS = (
    "Pick and place with random drop p",
    "Stack in order with noise n",
    "Stack in order with noise n, random drop p=0.1",
)
_T2_SETTINGS = (
    "Obstacle-avoidance with density d",
    "Move-box with random drop p",
    "Prepare-food with pick failure p1=0.1, random drop p",
)

# Table 1 (5.1): success % for SayCan, CLIPort, IM, DoReMi, IM-Oracle; time s for IM, DoReMi, IM-Oracle.
_T1: dict[tuple[str, str], tuple[list[Cell], list[Cell | None]]] = {
    (_T1_SETTINGS[0], "p=0"): ([(100, 0)] * 5, [(2.7, 0.0)] * 3),
    (_T1_SETTINGS[0], "p=0.2"): (
        [(81, 9), (100, 0), (100, 0), (100, 0), (100, 0)],
        [(3.4, 0.2), (3.0, 0.2), (3.4, 0.2)],
    ),
    (_T1_SETTINGS[0], "p=0.3"): (
        [(63, 9), (100, 0), (100, 0), (100, 0), (100, 0)],
        [(4.0, 0.2), (3.3, 0.2), (4.0, 0.2)],
    ),
    (_T1_SETTINGS[1], "n=0"): ([(100, 0)] * 5, [(7.2, 0.0)] * 3),
    (_T1_SETTINGS[1], "n=1"): ([(96, 4), (96, 4), (96, 4), (100, 0), (100, 0)], [(8.0, 3.0), (7.5, 0.5), (7.4, 0.5)]),
    (_T1_SETTINGS[1], "n=2"): ([(63, 9), (85, 7), (86, 7), (96, 4), (98, 2)], [(12.2, 5.3), (10.2, 1.7), (9.8, 2.0)]),
    (_T1_SETTINGS[1], "n=3"): ([(31, 11), (74, 10), (75, 8), (86, 8), (91, 7)], [None, (15.6, 3.2), (14.7, 2.3)]),
    (_T1_SETTINGS[2], "n=0"): ([(71, 9), (94, 7), (94, 6), (98, 4), (99, 1)], [(10.0, 3.6), (9.4, 1.7), (9.9, 1.9)]),
    (_T1_SETTINGS[2], "n=1"): ([(71, 9), (94, 7), (94, 7), (94, 7), (97, 2)], [(10.7, 3.9), (10.6, 3.2), (10.9, 3.0)]),
    (_T1_SETTINGS[2], "n=2"): ([(54, 12), (79, 9), (79, 8), (92, 6), (95, 3)], [None, (14.5, 3.4), (15.3, 3.5)]),
    (_T1_SETTINGS[2], "n=3"): ([(21, 9), (33, 10), (34, 10), (55, 10), (64, 8)], [None, None, None]),
}
_T1_SR = ("SayCan", "CLIPort", "IM", "DoReMi", "IM-Oracle")
_T1_TIME = ("IM", "DoReMi", "IM-Oracle")

# Table 2 (5.2.3): success % for SayCan, IM, Periodic replan, DoReMi, DoReMi-FT, IM-Oracle;
# time s for DoReMi, DoReMi-FT, IM-Oracle. DoReMi-FT (a fine-tuned detector) has no column here.
_T2: dict[tuple[str, str], tuple[list[Cell], list[Cell | None]]] = {
    (_T2_SETTINGS[0], "d=0"): ([(100, 0)] * 6, [(24.2, 0.8)] * 3),
    (_T2_SETTINGS[0], "d=0.3"): (
        [(68, 6), (68, 6), (59, 8), (92, 6), (92, 6), (68, 6)],
        [(31.2, 2.4), (31.2, 2.4), None],
    ),
    (_T2_SETTINGS[0], "d=0.6"): (
        [(40, 8), (40, 8), (37, 10), (90, 6), (90, 6), (40, 8)],
        [(34.3, 3.2), (34.3, 3.2), None],
    ),
    (_T2_SETTINGS[1], "p=0"): (
        [(98, 2), (98, 2), (96, 3), (97, 2), (97, 2), (98, 2)],
        [(32.2, 2.5), (32.2, 2.5), (32.1, 2.5)],
    ),
    (_T2_SETTINGS[1], "p=0.02"): (
        [(61, 7), (63, 7), (55, 9), (95, 4), (96, 4), (98, 2)],
        [(38.4, 3.0), (35.0, 3.0), (46.5, 4.7)],
    ),
    (_T2_SETTINGS[1], "p=0.04"): (
        [(42, 9), (46, 9), (38, 8), (94, 4), (96, 4), (96, 2)],
        [(43.6, 3.5), (37.3, 3.1), (61.2, 7.6)],
    ),
    (_T2_SETTINGS[2], "p=0"): (
        [(78, 5), (83, 4), (81, 5), (85, 6), (96, 3), (99, 1)],
        [None, (27.6, 2.7), (27.8, 3.0)],
    ),
    (_T2_SETTINGS[2], "p=0.02"): (
        [(49, 5), (56, 5), (50, 5), (66, 4), (93, 5), (97, 2)],
        [None, (31.0, 3.8), (36.8, 5.8)],
    ),
    (_T2_SETTINGS[2], "p=0.04"): (
        [(18, 5), (21, 7), (16, 6), (37, 8), (91, 6), (96, 2)],
        [None, (35.2, 6.5), (46.3, 7.5)],
    ),
}
_T2_SR = ("SayCan", "IM", "Periodic replan", "DoReMi", "DoReMi-FT", "IM-Oracle")
_T2_TIME = ("DoReMi", "DoReMi-FT", "IM-Oracle")


def paper_cells(suite: str) -> dict[tuple[str, str], dict[str, dict[str, Cell | None]]]:
    """{(setting, level): {variant: {"success": cell, "exec_time": cell or None}}} for table1/table2."""
    table, sr_names, time_names = {"table1": (_T1, _T1_SR, _T1_TIME), "table2": (_T2, _T2_SR, _T2_TIME)}[suite]
    out: dict[tuple[str, str], dict[str, dict[str, Any]]] = {}
    for key, (success, times) in table.items():
        row: dict[str, dict[str, Any]] = {name: {"success": cell} for name, cell in zip(sr_names, success, strict=True)}
        for name, cell in zip(time_names, times, strict=True):
            row.setdefault(name, {})["exec_time"] = cell
        out[key] = row
    return out


def has_paper_numbers(suite: str) -> bool:
    return suite in ("table1", "table2")
