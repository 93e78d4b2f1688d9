"""Homework library: problems, keys, checks and the usual mistakes.

Truth here is independent of the key: the camera each problem was drawn from
(synthetic ground truth), OpenCV's decomposition of the given M (a second
opinion), and wrong answers computed by hand with numpy the way a student
making each usual mistake would (not by the mistake models themselves).
"""

from __future__ import annotations

import json
import re

import cv2
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from calib.errors import CalibError
from calib.homework import (KINDS, RIG_NAMES, check, items_of, key_for, load_answers_text,
                            mistakes_for, new_problem, problem_from_dict)
from calib.homework.mistakes import predict
from calib.homework.problems import camera_of
from scenes import load_scene

SEEDS = st.integers(min_value=0, max_value=10**6)


def _as_json(values: dict) -> dict:
    """Answers as a student's JSON file holds them (lists and floats)."""
    return json.loads(json.dumps({k: np.asarray(v).tolist() for k, v in values.items()}))


# --- problems --------------------------------------------------------------------------------

@pytest.mark.parametrize("kind", KINDS)
def test_each_seed_gives_a_different_problem_and_the_same_seed_the_same(kind):
    texts = [new_problem(kind, seed, load_scene).to_json() for seed in range(8)]
    assert len(set(texts)) == len(texts)
    assert new_problem(kind, 3, load_scene).to_json() == texts[3]


@pytest.mark.parametrize("seed", range(6))
def test_the_rig_is_the_callers(seed):
    # The generator asks the caller for rigs by name, and a dlt problem's points are the given
    # rig's.
    asked = []

    def load_rig(name):
        asked.append(name)
        return load_scene(name)

    problem = new_problem("dlt", seed, load_rig)
    assert asked and set(asked) <= set(RIG_NAMES)
    rig_points = {tuple(x) for x in load_scene(asked[-1]).points_world_mm}
    assert {tuple(x) for x in problem.given["points_world_mm"]} <= rig_points


def test_the_same_seed_of_two_kinds_is_two_cameras():
    alphas = {camera_of(kind, 5, load_scene).alpha for kind in KINDS}
    assert len(alphas) == len(KINDS)


@settings(max_examples=40, deadline=None)
@given(seed=SEEDS, kind=st.sampled_from(KINDS))
def test_problem_cameras_are_realistic(seed, kind):
    cam = camera_of(kind, seed, load_scene)
    assert 500 <= cam.alpha <= 2000 and 500 <= cam.beta <= 2000
    assert abs(cam.u0 - cam.width_px / 2) <= 0.05 * cam.width_px + 1e-9
    assert abs(cam.v0 - cam.height_px / 2) <= 0.05 * cam.height_px + 1e-9
    assert cam.t_cam_world_mm[2] > 0
    skew_deg = abs(cam.theta_deg - 90.0)
    assert skew_deg == 0.0 if kind == "decompose-m34" else 0.05 <= skew_deg <= 1.0


def test_the_m34_problem_has_the_keys_the_homework_names():
    data = json.loads(new_problem("decompose-m34", 0, load_scene).to_json())
    for name in ("m1", "m2", "m3"):
        assert len(data[name]) == 3 and all(isinstance(x, float) for x in data[name])
    assert isinstance(data["m14"], float) and isinstance(data["m24"], float)
    assert (data["kind"] == "decompose-m34" and data["seed"] == 0 and data["version"] == 1
            and data["statement"])


def test_the_homogeneous_problems_draw_both_signs_of_M():
    signs = {int(np.sign(new_problem("decompose-homogeneous", s, load_scene).given["M"][2, 3]))
             for s in range(12)}
    assert signs == {-1, 1}


# --- keys against the truth ----------------------------------------------------------------

@settings(max_examples=40, deadline=None)
@given(seed=SEEDS, kind=st.sampled_from(KINDS))
def test_the_key_passes_its_own_check(seed, kind):
    # through the file format
    problem = problem_from_dict(json.loads(new_problem(kind, seed, load_scene).to_json()))
    key = key_for(problem)
    result = check(problem, _as_json(key.answers_dict()))
    assert result.all_correct, result.wrong


@settings(max_examples=40, deadline=None)
@given(seed=SEEDS, kind=st.sampled_from(KINDS))
def test_the_key_recovers_the_camera_the_problem_was_drawn_from(seed, kind):
    cam = camera_of(kind, seed, load_scene)
    v = key_for(new_problem(kind, seed, load_scene)).values
    # The given M carries 10 significant digits: the key is the camera to ~1e-8. The dlt pixels are
    # rounded to 1e-6 px, which a 10-point rig amplifies to ~1e-6 (measured worst 8e-7 over 150
    # seeds).
    rel = 1e-5 if kind == "dlt" else 1e-7
    for name in ("alpha", "beta", "u0", "v0"):
        assert v[name] == pytest.approx(getattr(cam, name), rel=rel)
    R = np.stack([v["r1"], v["r2"], v["r3"]])
    np.testing.assert_allclose(R, cam.R_cam_world, atol=rel)
    t = v["t"] if "t" in v else np.array([v["tx"], v["ty"], v["tz"]])
    np.testing.assert_allclose(t, cam.t_cam_world_mm, rtol=0,
                               atol=10 * rel * np.linalg.norm(cam.t_cam_world_mm))
    if "theta" in v:
        assert v["theta"] == pytest.approx(cam.theta, abs=rel)
    if kind == "decompose-m34":
        assert v["m34"] == pytest.approx(cam.t_cam_world_mm[2], rel=1e-7)
    if kind == "decompose-homogeneous":
        assert v["epsilon"] == int(np.sign(new_problem(kind, seed, load_scene).given["M"][2, 3]))


@pytest.mark.parametrize("kind", ["decompose-m34", "decompose-homogeneous"])
@pytest.mark.parametrize("seed", range(6))
def test_the_key_agrees_with_opencv(kind, seed):
    problem = new_problem(kind, seed, load_scene)
    key = key_for(problem)
    g = problem.given
    M = g["M"] if kind == "decompose-homogeneous" else np.array(
        [[*g["m1"], g["m14"]], [*g["m2"], g["m24"]], [*g["m3"], 1.0]])
    M = M * np.sign(M[2, 3])  # t_z > 0: the positive scale of K [R | t]
    K, R, C_h = cv2.decomposeProjectionMatrix(M)[:3]
    K = K / K[2, 2]
    v = key.values
    theta = v.get("theta", np.pi / 2)
    assert K[0, 0] == pytest.approx(v["alpha"], rel=1e-8)
    assert K[0, 1] == pytest.approx(-v["alpha"] / np.tan(theta), abs=1e-6)
    assert K[1, 1] == pytest.approx(v["beta"] / np.sin(theta), rel=1e-8)
    assert (K[0, 2], K[1, 2]) == pytest.approx((v["u0"], v["v0"]), rel=1e-8)
    np.testing.assert_allclose(R, np.stack([v["r1"], v["r2"], v["r3"]]), atol=1e-8)
    t = v["t"] if "t" in v else np.array([v["tx"], v["ty"], v["tz"]])
    np.testing.assert_allclose(-R @ (C_h[:3, 0] / C_h[3, 0]), t, atol=1e-6 * np.linalg.norm(t))


def test_a_dlt_problem_fixes_its_camera_uniquely():
    # Seed 232256 once drew 9 points on one face and 1 on the other: P had two null vectors and the
    # key's M put 9 points behind the camera. The generator now redraws such a subset.
    problem = new_problem("dlt", 232256, load_scene)
    key = key_for(problem)
    assert key.values["alpha"] == pytest.approx(camera_of("dlt", 232256, load_scene).alpha,
                                                rel=1e-5)
    assert check(problem, key.answers_dict()).all_correct


def test_the_dlt_key_reads_the_homogeneous_derivation():
    key = key_for(new_problem("dlt", 2, load_scene))
    assert [s.eq for s in key.steps][:3] == ["1", "2", "2"]
    assert np.linalg.norm(key.values["M"]) == pytest.approx(1.0)
    assert (key.step_for("M").eq == "2" and key.step_for("theta").eq == "8"
            and key.step_for("r1").eq == "9")


def test_the_m34_key_reads_every_answer_from_the_step_of_its_equation():
    key = key_for(new_problem("decompose-m34", 4, load_scene))
    eqs = {it.name: key.step_for(it.name).eq for it in items_of("decompose-m34")}
    assert eqs == {"m34": "14", "alpha": "15", "beta": "15", "u0": "15", "v0": "15", "r3": "15",
                   "r1": "16", "r2": "16", "tx": "16", "ty": "16", "tz": "16"}


# --- checks: tolerances and M up to scale ---------------------------------------------------

def test_a_change_just_inside_the_tolerance_passes_and_just_outside_fails():
    problem = new_problem("decompose-m34", 1, load_scene)
    key = key_for(problem)
    alpha = key.values["alpha"]
    ok = check(problem, {**key.answers_dict(), "alpha": alpha * (1 + 0.9e-4)})
    bad = check(problem, {**key.answers_dict(), "alpha": alpha * (1 + 1.1e-4)})
    assert ok.all_correct
    assert bad.wrong == ["alpha"] and "relative 0.0001" in bad.verdict("alpha").rule
    assert bad.verdict("alpha").hint.startswith("alpha = m34^2 |m1 x m3|")


@pytest.mark.parametrize("scale", [1.0, -1.0, 3.7e5, -2.5e-3])
def test_dlt_accepts_M_up_to_scale_and_sign(scale):
    problem = new_problem("dlt", 0, load_scene)
    key = key_for(problem)
    answers = {**key.answers_dict(), "M": (scale * key.values["M"]).ravel().tolist()}
    assert check(problem, answers).all_correct


def test_dlt_rejects_an_M_with_one_entry_of_its_smallest_row_changed():
    problem = new_problem("dlt", 0, load_scene)
    key = key_for(problem)
    M = key.values["M"].copy()
    M[2, 0] *= 1.01  # a3 is ~1e-6 of |M|: an absolute tolerance on |M| would miss this
    result = check(problem, {**key.answers_dict(), "M": M.tolist()})
    assert result.wrong == ["M"]


# --- every usual mistake, as the mistake models predict it --------------------------------

CASES = [(kind, m.name) for kind in KINDS for m in mistakes_for(kind)]


@pytest.mark.parametrize("kind,mistake", CASES)
@pytest.mark.parametrize("seed", range(4))
def test_each_mistake_model_is_recognised_and_named(kind, mistake, seed):
    problem = new_problem(kind, seed, load_scene)
    key = key_for(problem)
    model = next(m for m in mistakes_for(kind) if m.name == mistake)
    predicted = predict(model, key.values)
    result = check(problem, _as_json(predicted))
    assert not result.all_correct
    assert [f.mistake.name for f in result.mistakes] == [mistake]
    assert all(result.verdict(n).mistakes == (mistake,) for n in result.wrong)


# --- the usual mistakes, made by hand the way a student makes them -------------------------

def _student_m34(problem, *, m34_sign=1, square=2, r_scale=True, t_scale=True, r1_with_v0=False,
                 swap_r=False, flip_r1=False, transpose=False) -> dict:
    """A student's numpy answer to the lecture's homework (eqs. 14-16), with optional mistakes."""
    g = problem.given
    m1, m2, m3 = (np.asarray(g[k]) for k in ("m1", "m2", "m3"))
    m34 = m34_sign / np.linalg.norm(m3)
    f = m34**square
    alpha, beta = f * np.linalg.norm(np.cross(m1, m3)), f * np.linalg.norm(np.cross(m2, m3))
    u0, v0 = f * m1 @ m3, f * m2 @ m3
    s = m34 if r_scale else 1.0
    r1 = s / alpha * (m1 - (v0 if r1_with_v0 else u0) * m3)
    r2 = s / beta * (m2 - v0 * m3)
    r3 = s * m3
    if swap_r:
        r1, r2 = r2, r1
    if flip_r1:
        r1 = -r1
    if transpose:
        r1, r2, r3 = np.stack([r1, r2, r3]).T
    k = m34 if t_scale else 1.0
    tx, ty, tz = k / alpha * (g["m14"] - u0), k / beta * (g["m24"] - v0), k
    return _as_json(dict(m34=m34, alpha=alpha, beta=beta, u0=u0, v0=v0, r1=r1, r2=r2, r3=r3,
                         tx=tx, ty=ty, tz=tz))


def _student_homogeneous(problem, *, epsilon_flip=False, degrees=False, no_rho2=False) -> dict:
    """A student's numpy answer by eqs. (5)-(9), with optional mistakes."""
    M = problem.given["M"]
    a1, a2, a3, b = M[0, :3], M[1, :3], M[2, :3], M[:, 3]
    eps = np.sign(b[2]) * (-1 if epsilon_flip else 1)  # t_z = rho b3 > 0
    rho = eps / np.linalg.norm(a3)
    f = 1.0 if no_rho2 else rho**2
    r3 = rho * a3
    u0, v0 = f * a1 @ a3, f * a2 @ a3
    c13, c23 = np.cross(a1, a3), np.cross(a2, a3)
    theta = np.arccos(-(c13 @ c23) / (np.linalg.norm(c13) * np.linalg.norm(c23)))
    alpha, beta = f * np.linalg.norm(c13) * np.sin(theta), f * np.linalg.norm(c23) * np.sin(theta)
    r1 = c23 / np.linalg.norm(c23)
    r2 = np.cross(r3, r1)
    K = np.array([[alpha, -alpha / np.tan(theta), u0], [0, beta / np.sin(theta), v0], [0, 0, 1]])
    t = rho * np.linalg.solve(K, b)
    return _as_json(dict(rho=rho, epsilon=int(eps), u0=u0, v0=v0,
                         theta=np.degrees(theta) if degrees else theta,
                         alpha=alpha, beta=beta, r1=r1, r2=r2, r3=r3, t=t))


M34_BY_HAND = [
    ({}, None),
    ({"m34_sign": -1}, "m34_sign"),
    ({"square": 0}, "m34_squared_forgotten"),
    ({"square": 1}, "m34_not_squared"),
    ({"t_scale": False}, "t_without_m34"),
    ({"r_scale": False}, "r_without_m34"),
    ({"swap_r": True}, "r1_r2_swapped"),
    ({"flip_r1": True}, "r1_sign"),
    ({"transpose": True}, "R_transposed"),
    ({"r1_with_v0": True}, "u0_v0_swapped_in_r"),
]


@pytest.mark.parametrize("mistakes,expected", M34_BY_HAND,
                         ids=[e or "none" for _, e in M34_BY_HAND])
@pytest.mark.parametrize("seed", [0, 11, 222])
def test_mistakes_made_by_hand_in_the_lecture_homework_are_named(mistakes, expected, seed):
    problem = new_problem("decompose-m34", seed, load_scene)
    result = check(problem, _student_m34(problem, **mistakes))
    names = [f.mistake.name for f in result.mistakes]
    assert names == ([expected] if expected else []) and result.all_correct == (expected is None)


def test_forgetting_m34_squared_propagates_yet_is_named_once():
    # alpha = |m1 x m3| and u0 = m1 . m3 by hand also spoil r1, r2, t_x, t_y downstream;
    # the checker names the cause and leaves the rest as plainly wrong (with their formulas).
    problem = new_problem("decompose-m34", 2, load_scene)
    result = check(problem, _student_m34(problem, square=0))
    assert [f.mistake.name for f in result.mistakes] == ["m34_squared_forgotten"]
    assert set(result.mistakes[0].items) == {"alpha", "beta", "u0", "v0"}


HOMOGENEOUS_BY_HAND = [({}, None), ({"epsilon_flip": True}, "epsilon_sign"),
                       ({"degrees": True}, "theta_in_degrees"),
                       ({"no_rho2": True}, "rho_squared_forgotten")]


@pytest.mark.parametrize("mistakes,expected", HOMOGENEOUS_BY_HAND,
                         ids=[e or "none" for _, e in HOMOGENEOUS_BY_HAND])
@pytest.mark.parametrize("seed", [0, 5, 77])
def test_mistakes_made_by_hand_in_eqs_5_to_9_are_named(mistakes, expected, seed):
    problem = new_problem("decompose-homogeneous", seed, load_scene)
    result = check(problem, _student_homogeneous(problem, **mistakes))
    names = [f.mistake.name for f in result.mistakes]
    # t = rho K^-1 b with the wrong K is wrong too, unexplained
    if expected == "rho_squared_forgotten":
        assert names == [expected]
    else:
        assert (names == ([expected] if expected else [])
                and result.all_correct == (expected is None))


def test_two_mistakes_at_once_are_both_named():
    problem = new_problem("decompose-m34", 9, load_scene)
    result = check(problem, _student_m34(problem, m34_sign=-1, swap_r=True))
    assert {f.mistake.name for f in result.mistakes} >= {"m34_sign"}
    problem = new_problem("decompose-homogeneous", 9, load_scene)
    answers = {**_student_homogeneous(problem, degrees=True),
               "u0": _student_homogeneous(problem)["v0"],
               "v0": _student_homogeneous(problem)["u0"]}
    assert ({f.mistake.name for f in check(problem, answers).mistakes}
            == {"theta_in_degrees", "u0_v0_swapped"})


def test_a_mistake_is_named_only_when_the_answer_matches_it_at_its_own_scale():
    # |m1 x m3| is ~1e-6 of alpha: held to alpha's tolerance (0.1 px) any small number would match.
    problem = new_problem("decompose-m34", 7, load_scene)
    key = key_for(problem)
    unscaled = key.values["alpha"] / key.values["m34"] ** 2
    for factor, named in [(1.0, ["m34_squared_forgotten"]), (1 + 3e-4, []), (3.0, [])]:
        result = check(problem, {**key.answers_dict(), "alpha": unscaled * factor})
        assert [f.mistake.name for f in result.mistakes] == named
        assert result.verdict("alpha").hint == ("" if named
                                                else "alpha = m34^2 |m1 x m3|  (eq. 15)")


def test_messages_teach_with_an_equation_number():
    for kind in KINDS:
        for m in mistakes_for(kind):
            assert re.search(r"eqs?\. \(?\d", m.message.lower()) and len(m.message) > 80, m.name


# --- answers: JSON, CSV and the malformed ---------------------------------------------------

def test_csv_answers_are_the_same_as_json():
    problem = new_problem("decompose-m34", 3, load_scene)
    key = key_for(problem).answers_dict()
    lines = ["key,value,value,value", "# from a spreadsheet", f"problem,{problem.id}"]
    lines += [f"{k}," + ",".join(repr(float(x)) for x in np.atleast_1d(v)) for k, v in key.items()]
    raw = load_answers_text("\n".join(lines) + "\n", "a.csv", csv=True)
    assert check(problem, raw).all_correct


MALFORMED = [
    ('{"m34": 1}', "missing alpha"),
    ('{"m34": 1, "alpha": 1, "beta": 1, "u0": 1, "v0": 1, "r1": [1, 2], "r2": [1, 2, 3], '
     '"r3": [1, 2, 3], "tx": 1, "ty": 1, "tz": 1}', "'r1' must be 3 numbers, got 2 values"),
    ('{"m34": "abc", "alpha": 1, "beta": 1, "u0": 1, "v0": 1, "r1": [1, 2, 3], "r2": [1, 2, 3], '
     '"r3": [1, 2, 3], "tx": 1, "ty": 1, "tz": 1}', "'m34' must be a number, got the text 'abc'"),
    ("", "empty"),
    ("[1, 2]", "must be a JSON object"),
    ("{oops", "not valid JSON"),
]


@pytest.mark.parametrize("text,message", MALFORMED)
def test_malformed_answers_say_what_is_wrong_in_one_line(text, message):
    problem = new_problem("decompose-m34", 0, load_scene)
    with pytest.raises(CalibError) as err:
        check(problem, load_answers_text(text, "a.json"))
    assert message in str(err.value) and "\n" not in str(err.value)


def test_a_csv_with_a_bad_line_names_the_line():
    with pytest.raises(CalibError, match=r"a.csv line 3: expected 'key,value"):
        load_answers_text("m34,1\nalpha,2\njust-a-word\n", "a.csv", csv=True)
    problem = new_problem("decompose-m34", 0, load_scene)
    text = "\n".join(f"{it.name}," + ",".join(["1"] * it.size) for it in items_of("decompose-m34"))
    with pytest.raises(CalibError,
                       match=r"a.csv line 2: 'alpha' must be a number, got the text 'x1'"):
        check(problem, load_answers_text(text.replace("alpha,1", "alpha,x1"), "a.csv", csv=True))


def test_partial_answers_are_checked_item_by_item():
    problem = new_problem("decompose-m34", 0, load_scene)
    key = key_for(problem).answers_dict()
    result = check(problem, {"m34": key["m34"], "alpha": 1.0}, partial=True)
    assert result.verdict("m34").status == "correct" and result.verdict("alpha").status == "wrong"
    assert result.verdict("r1").status == "missing" and not result.all_correct


def test_unknown_keys_are_noted_not_fatal():
    problem = new_problem("decompose-m34", 0, load_scene)
    result = check(problem, {**key_for(problem).answers_dict(), "theta_deg": 90})
    assert result.all_correct and any("theta_deg" in n for n in result.notes)
