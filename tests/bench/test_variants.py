"""``bench.variants``: named MPC variants beside the planners of one bench run
(``hawheel bench --mpc NAME:KEY=VALUE,...``)."""

from __future__ import annotations

import json

import pytest

from hawheel_core.bench.runner import Job, make_jobs, run_job, run_suite
from hawheel_core.bench.variants import MpcVariant, parse_overrides, parse_variant
from hawheel_core.cli import main
from hawheel_core.params import MpcParams


def test_a_variant_reads_each_field_as_its_type() -> None:
    v = parse_variant("tight:ped_growth=0.15, passing_people=3,forward_row=true,"
                      "mpc.person_memory=id")
    assert v.name == "tight" and v.base == "mpc"
    assert dict(v.overrides) == {"ped_growth": 0.15, "passing_people": 3,
                                 "forward_row": True, "person_memory": "id"}
    mp = v.apply(MpcParams())
    assert (mp.ped_growth, mp.passing_people, mp.forward_row, mp.person_memory) == (
        0.15, 3, True, "id")
    assert mp.v_max == MpcParams().v_max  # the rest as given
    assert parse_variant("s@search_mpc_smooth:v_max=0.5").base == "search_mpc_smooth"


@pytest.mark.parametrize(("text", "says"), [
    ("x:ped_growh=0.1", "ped_growh: not an MPC parameter (did you mean ped_growth"),
    ("x:ped_growth=-1", "ped_growth = -1.0: must be >= 0"),
    ("x:passing_people=two", "passing_people must be a whole number, got 'two'"),
    ("x:forward_row=yes", "forward_row must be true or false"),
    ("x:person_memory=face", "person_memory = 'face': must be one of"),
    ("x:reference=line", "reference: set by the bench itself"),
    ("x:time_limit=1", "time_limit: set by the bench itself"),
    ("x:v_max", "'v_max': expected KEY=VALUE"),
    ("x", "expected NAME:KEY=VALUE"),
    ("orca:v_max=0.5", "'orca' names a bench planner"),
    ("2fast:v_max=0.5", "a variant's name is a letter"),
    ("x@orca:v_max=0.5", "x@orca: a variant runs one of mpc"),
])
def test_a_bad_variant_says_what_is_wrong(text: str, says: str) -> None:
    with pytest.raises(ValueError) as err:
        parse_variant(text)
    assert says in str(err.value)


def test_names_are_unique_in_a_run() -> None:
    a = parse_variant("a:v_max=0.5")
    with pytest.raises(ValueError, match="another variant of the run has this name"):
        parse_variant("a:v_max=0.6", taken=["a"])
    with pytest.raises(ValueError, match="used twice"):
        make_jobs("circle", [0], ["mpc"], variants=[a, a])
    assert parse_overrides([]) == {}


def test_a_variant_drives_with_its_parameters_under_its_name() -> None:
    base = run_job(Job("circle", 20000, "mpc"))
    same = MpcVariant("same", (("ped_growth", MpcParams().ped_growth),))
    rec = run_job(Job("circle", 20000, same.name, variant=same))
    assert rec["planner"] == "same" and rec["outcome"] == base["outcome"] == "success"
    for key in ("time_to_goal_s", "path_length_m", "jerk_rms", "min_dist_m"):
        assert rec[key] == base[key]  # the default's episode, to the bit
    slow = parse_variant("slow:v_max=0.4")
    rec = run_job(Job("circle", 20000, slow.name, variant=slow))
    # 8 m across at 0.4 m/s at most: no earlier than 20 s (the default: under 17 s)
    assert rec["outcome"] == "timeout" or rec["time_to_goal_s"] >= 8.0 / 0.4
    assert base["time_to_goal_s"] < 17.0


def test_the_table_has_the_variants_after_the_planners(tmp_path) -> None:
    vs = [parse_variant("zz:v_max=0.5"), parse_variant("aa:v_max=0.6")]
    res = run_suite("circle", [20000], ["straight"], progress=False, plots=False,
                    time_limit=2.0, variants=vs, out=tmp_path)
    header = res["table"].splitlines()[2]
    assert header.index("straight") < header.index("aa") < header.index("zz")
    lines = (tmp_path / "episodes.jsonl").read_text().splitlines()
    names = [json.loads(line)["planner"] for line in lines]
    assert names == ["straight", "aa", "zz"]


def test_cli_runs_variants_and_refuses_a_bad_one_before_any_work(tmp_path, capsys) -> None:
    out = tmp_path / "run"
    assert main(["bench", "circle", "--seeds", "1", "--planners", "straight", "--mpc",
                 "slow:v_max=0.5", "--out", str(out), "--quiet", "--no-plots",
                 "--time-limit", "2"]) == 0
    assert "| straight | slow |" in capsys.readouterr().out
    bad = tmp_path / "bad"
    assert main(["bench", "circle", "--seeds", "1", "--mpc", "x:v_mx=0.5", "--out",
                 str(bad), "--quiet"]) == 1
    err = capsys.readouterr().err
    assert "--mpc x:v_mx=0.5: v_mx: not an MPC parameter (did you mean v_max" in err
    assert "Traceback" not in err and not bad.exists()
