"""A gains file records the sliding-mode law its gains were made for, and what reads the
file flies that law: ``nsvctl paper``, ``nsvctl compare``, campaigns, tunings.  A cascade
refuses options of another law, and a file written before files recorded the law is
refused when its super-twisting gains say it may be a super-twisting tuning."""

from dataclasses import replace
import json

import pytest

from nsvctl import CascadeOptions, LawGains, nsv_cascade
from nsvctl.analysis.campaign import Campaign, configure_case
from nsvctl.analysis.compare import simulate_controller
from nsvctl.analysis.tune import controller_label, controller_of, load_tuning
from nsvctl.blocks.params import GAIN_SETS
from nsvctl.files.gains_file import load_gains, write_gains
from nsvctl.files.integrity import document_hash
from nsvctl.studies.paper import run_paper
from nsvctl.studies.scenario import Scenario
from nsvctl.studies.study import run_scenario


def twisting_gains(law="super_twisting"):
    """The ``tuned`` set with super-twisting gains k1, k2 of its own."""
    tuned = GAIN_SETS["tuned"]
    loops = {
        loop: replace(
            getattr(tuned, loop), law=LawGains(B=getattr(tuned, loop).law.B, k1=0.3, k2=0.05)
        )
        for loop in ("slow", "fast")
    }
    return replace(tuned, **loops, name="st", law=law)


def old_file(path, gains, version=2):
    """A file as written before files recorded the law (version 2, checksummed)."""
    body = {
        "format": "nsvctl-gains",
        "version": version,
        "controller": "tsm",
        "name": gains.name,
        "gains": gains.to_dict(),
    }
    if version >= 2:
        body["sha256"] = document_hash(body)
    path.write_text(json.dumps(body))
    return path


def test_a_gains_file_keeps_the_law_of_its_gains(tmp_path):
    for law in ("super_twisting", "tsm", None):
        path = write_gains(tmp_path / f"{law}.json", twisting_gains(law), "st")
        assert json.loads(path.read_text())["law"] == law
        assert load_gains(path) == twisting_gains(law)


def test_a_file_from_before_the_law_was_recorded_is_tsm_unless_its_k1_k2_say_otherwise(tmp_path):
    assert load_gains(old_file(tmp_path / "tsm.json", GAIN_SETS["tuned"])).law == "tsm"
    with pytest.raises(
        ValueError,
        match=r"st.json: law: not recorded \(version 2\), and "
        r"slow.law.k1, slow.law.k2, fast.law.k1, fast.law.k2 "
        r"are not their defaults.*'super_twisting'",
    ):
        load_gains(old_file(tmp_path / "st.json", twisting_gains()))
    body = json.loads(write_gains(tmp_path / "v3.json", twisting_gains(), "st").read_text())
    del body["law"]
    body["sha256"] = document_hash({k: v for k, v in body.items() if k != "sha256"})
    (tmp_path / "v3.json").write_text(json.dumps(body))
    with pytest.raises(ValueError, match=r"v3.json: law: missing \(required in version 3"):
        load_gains(tmp_path / "v3.json")
    body = {**body, "version": 1, "law": "twisting"}
    del body["sha256"]
    (tmp_path / "bad.json").write_text(json.dumps(body))
    with pytest.raises(ValueError, match=r"bad.json: law='twisting'.*'tsm', 'super_twisting'"):
        load_gains(tmp_path / "bad.json")


def test_a_cascade_refuses_options_of_another_law_than_its_gains():
    with pytest.raises(
        ValueError,
        match=r"CascadeOptions.law='tsm': the gains 'st' were made "
        r"for law 'super_twisting'",
    ):
        nsv_cascade(twisting_gains(), CascadeOptions())
    nsv_cascade(twisting_gains(None), CascadeOptions())  # gains of any law
    assert CascadeOptions().flying(twisting_gains()).law == "super_twisting"
    assert CascadeOptions().flying("tuned") == CascadeOptions()


@pytest.mark.slow
def test_paper_and_compare_fly_the_law_of_a_gains_file(tmp_path):
    scenario = Scenario(T=1.0)
    path = write_gains(tmp_path / "st.json", twisting_gains(), "st")
    paper = run_paper(
        str(tmp_path / "out"),
        gains=[str(path)],
        deltas=["saturation"],
        scenario=scenario,
        figures=False,
        verbose=False,
        t_skip=0.5,
    )
    assert paper[0].options.law == "super_twisting"
    twisting = run_scenario(
        scenario, twisting_gains(), CascadeOptions(law="super_twisting"), t_skip=0.5
    ).metrics
    paper_law = run_scenario(scenario, twisting_gains(None), CascadeOptions(), t_skip=0.5).metrics
    assert paper[0].metrics == twisting != paper_law  # the law changes the flight
    compared = simulate_controller(load_gains(path), scenario)
    flown = simulate_controller(
        twisting_gains(None), scenario, CascadeOptions(law="super_twisting")
    )
    assert (compared.outputs == flown.outputs).all()


def test_a_campaign_flies_its_gains_files_law_and_a_tuning_records_its_own(tmp_path):
    path = str(write_gains(tmp_path / "st.json", twisting_gains(), "st"))
    campaign = Campaign(name="c", cases=1, seed=0, gains=path)
    assert campaign.law == "super_twisting"
    assert configure_case(campaign, {})[1].law == "super_twisting"
    with pytest.raises(
        ValueError,
        match=r"Campaign.options.law='tsm': the gains file .*st.json "
        r"was made for law 'super_twisting'",
    ):
        Campaign(name="c", cases=1, seed=0, gains=path, options={"law": "tsm"})
    toml = tmp_path / "t.toml"
    toml.write_text(
        'name = "t"\ncases = 1\nseed = 0\n[options]\nlaw = "super_twisting"\n'
        '[tune]\ntrials = 2\n[tune.parameters]\n'
        '"slow.law.k1" = { low = 0.1, high = 1.0 }\n'
    )
    definition = load_tuning(str(toml))
    assert controller_of(definition, {"slow.law.k1": 0.5}).law == "super_twisting"
    assert (
        controller_label({"controller": "tsm", "options": {"law": "super_twisting"}})
        == "tsm (super_twisting)"
    )
    assert controller_label({"controller": "lqr_aw", "options": {}}) == "lqr_aw"
