"""The lesson-02 humanoid: kinematics, the ZMP pattern generator, and the expert really walking."""

import mujoco
import numpy as np
import pytest

from labkit.humanoid import GaitConfig, Simulator, WalkingExpert
from labkit.humanoid.ik import leg_fk, leg_ik, rot_x, rot_y, rot_z
from labkit.humanoid.robot import JOINT_NAMES, LEG_JOINTS, RobotConfig, joint_qpos_indices, load_model
from labkit.humanoid.zmp import PreviewController, straight_walk, zmp_reference


@pytest.fixture(scope="module")
def expert():
    return WalkingExpert()


@pytest.fixture(scope="module")
def expert_walk(expert):
    _, q = expert.trajectory()
    return Simulator().play(q, expert.initial_pelvis())


def test_robot_is_kid_size():
    model = load_model()
    assert model.nu == len(JOINT_NAMES) == 20
    assert 2.5 <= model.body_subtreemass[model.body("torso").id] <= 3.5
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    top = data.geom_xpos[:, 2].max() + 0.04
    assert 0.4 <= top <= 0.6


def random_leg_angles(rng):
    return np.array(
        [
            rng.uniform(-0.5, 0.5),
            rng.uniform(-0.4, 0.4),
            rng.uniform(-1.0, 0.4),
            rng.uniform(0.2, 2.0),
            rng.uniform(-0.8, 0.8),
            rng.uniform(-0.4, 0.4),
        ]
    )


def test_ik_round_trips_mujoco_forward_kinematics():
    """Angles -> MuJoCo's foot pose -> closed-form IK -> the same angles, for tilted pelvises."""
    config = RobotConfig()
    model = load_model(config)
    data = mujoco.MjData(model)
    qadr = joint_qpos_indices(model)
    rng = np.random.default_rng(0)
    for _ in range(100):
        pelvis = rng.uniform(-0.1, 0.1, 3) + (0, 0, 0.3)
        body_rot = rot_z(rng.uniform(-0.3, 0.3)) @ rot_x(rng.uniform(-0.2, 0.2)) @ rot_y(rng.uniform(-0.2, 0.2))
        q = np.zeros(20)
        for side in "lr":
            q[[JOINT_NAMES.index(n) for n in LEG_JOINTS[side]]] = random_leg_angles(rng)
        data.qpos[:3] = pelvis
        mujoco.mju_mat2Quat(data.qpos[3:7], body_rot.flatten())
        data.qpos[qadr] = q
        mujoco.mj_kinematics(model, data)
        for side, y in (("l", config.hip_width), ("r", -config.hip_width)):
            idx = [JOINT_NAMES.index(n) for n in LEG_JOINTS[side]]
            foot = model.body(f"{side}_foot").id
            ankle, foot_rot = data.xpos[foot], data.xmat[foot].reshape(3, 3)
            hip = pelvis + body_rot @ np.array([0, y, 0])
            fk_pos, fk_rot = leg_fk(hip, body_rot, q[idx], config.thigh, config.shank)
            np.testing.assert_allclose(fk_pos, ankle, atol=1e-9)
            np.testing.assert_allclose(fk_rot, foot_rot, atol=1e-9)
            np.testing.assert_allclose(
                leg_ik(hip, body_rot, ankle, foot_rot, config.thigh, config.shank), q[idx], atol=1e-8
            )


def test_preview_control_tracks_the_zmp_reference():
    plan = straight_walk(10, 0.06, 0.09, 0.5, 0.2, 1.0, 1.0)
    times = np.arange(0, plan.t_end, 0.01)
    ref = zmp_reference(plan, times)
    controller = PreviewController(0.01, 0.27, horizon=1.6, r=1e-6)
    assert np.all(controller.g_p[:50] < 0)  # the future reference pulls the CoM ahead
    for axis in range(2):
        states, _, zmp = controller.run(ref[:, axis])
        assert np.abs(zmp - ref[:, axis]).max() < 0.01  # within 1 cm, on 6 x 10 cm feet
        assert abs(states[-1, 0] - ref[-1, axis]) < 1e-3  # ends at rest over the feet


def test_gait_cycle_is_periodic_in_steady_state(expert):
    first, last = expert.looped_steps()
    period = expert.cycle_period
    t = np.arange(0, period, 0.05)
    for step in (first, last - 2):
        start = expert.plan.step_start[step]
        a = np.array([expert.joint_targets(start + s) for s in t])
        b = np.array([expert.joint_targets(start + period + s) for s in t])
        assert np.abs(a - b).max() < np.radians(0.01)


def test_expert_walks_30_steps_without_falling(expert, expert_walk):
    assert expert.gait.n_steps == 30
    assert not expert_walk.fell, f"fell at t={expert_walk.fall_time}"
    assert expert_walk.duration >= expert.duration - 0.02
    assert expert_walk.max_tilt_deg < 15.0
    assert expert_walk.min_height > 0.8 * expert.pelvis_height
    assert abs(expert_walk.distance - expert.planned_distance) <= 0.1 * expert.planned_distance
    assert abs(expert_walk.lateral) < 0.1


def test_walking_needs_the_lateral_sway():
    """Without the CoM sway the robot tips over the swing foot on its first steps."""
    expert = WalkingExpert(GaitConfig(n_steps=4, sway_gain=0.0))
    _, q = expert.trajectory()
    assert Simulator().play(q, expert.initial_pelvis()).fell


def test_looped_cycle_reproduces_the_expert(expert, expert_walk):
    t, _ = expert.gait_cycle(dt=expert.gait.control_dt)
    cycle = np.array([expert.joint_targets(expert.cycle_start + s) for s in t])
    spliced = expert.splice_cycle(cycle)
    np.testing.assert_allclose(spliced, expert.trajectory()[1], atol=np.radians(0.01))
    with pytest.raises(ValueError):
        expert.splice_cycle(cycle[:-1])


def test_playback_is_deterministic(expert):
    _, q = expert.trajectory()
    q = q[:300]
    a = Simulator().play(q, expert.initial_pelvis())
    b = Simulator().play(q, expert.initial_pelvis())
    np.testing.assert_array_equal(a.pelvis, b.pelvis)
    np.testing.assert_array_equal(WalkingExpert().trajectory()[1][:300], q)


def test_ankle_feedback_survives_a_push_that_topples_the_time_indexed_gait(expert):
    from labkit.humanoid import Push
    from labkit.humanoid.stabilized import StabilizedExpert

    push = Push(8.0, (8.0, 0.0), 0.1)
    _, q = expert.trajectory()
    assert Simulator().play(q, expert.initial_pelvis(), push=push).fell
    stabilized = StabilizedExpert(expert)
    result, log = stabilized.rollout(push=push, record=True)
    assert not result.fell
    assert log["obs"].shape == (stabilized.k_end - stabilized.k_begin, 5)
    np.testing.assert_array_equal(log["action"], log["expert_action"])


def test_gait_dataset_and_yardsticks(expert):
    from labkit.humanoid.data import gait_dataset, heldout_rmse_deg, wrap_jump_deg

    data = gait_dataset(expert)
    assert data.t.shape == (125,) and data.q.shape == (125, 20) and data.period == 1.0
    np.testing.assert_allclose(data.t_heldout - data.t, 0.004)

    def exact(t):
        return np.array([expert.joint_targets(expert.cycle_start + s) for s in t])

    assert heldout_rmse_deg(exact, data) < 1e-9
    assert wrap_jump_deg(exact, data.period) < 0.01

    def late(t):  # (4 ms late)
        return exact(np.asarray(t) + 0.004)

    assert heldout_rmse_deg(late, data) > 0.05

    def ramp(t):
        return exact(t) + np.asarray(t)[:, None] * np.radians(2.0)

    assert abs(wrap_jump_deg(ramp, data.period) - 2.0) < 0.02


def test_gait_measures_and_the_lesson_scheme(expert):
    """The grader's yardsticks (q4) on the expert's own cycle, then on a kicked one; the stand-in's recipe."""
    from labkit.humanoid.data import gait_dataset, gait_measures, lesson_scheme

    def exact(t):
        return np.array([expert.joint_targets(expert.cycle_start + s) for s in t])

    grid, control, ends = np.linspace(0, 1, 37, endpoint=False), np.arange(100) * 0.01, np.array([1 - 1e-6, 0.0])
    rmse, jump, walk, ratio = gait_measures(grid, exact(grid), exact(control), exact(ends))
    assert rmse < 1e-9 and jump < 0.01 and not walk.fell and abs(ratio - 1) < 0.02
    rmse, jump, walk, ratio = gait_measures(
        grid, exact(grid) + np.radians(1.0), exact(control), exact(ends) + [[0.1], [0]]
    )
    assert abs(rmse - 1.0) < 1e-6 and abs(jump - np.degrees(0.1)) < 1e-3
    calls = []
    net, mean, std = lesson_scheme(
        lambda n: calls.append(("net", n)) or "net",
        lambda *a, **k: calls.append((a[3], k)),
        lambda t: t[:, None],
        gait_dataset(expert),
        1,
        epochs=7,
    )
    assert (
        net == "net" and calls == [("net", 1), (7, {"lr": 1e-2, "final_lr": 1e-5})] and mean.shape == std.shape == (20,)
    )


@pytest.mark.slow
def test_grading_mode_keeps_w2s_effect(tmp_path, monkeypatch):
    """w2's model answer (and the feedback page) in grading mode: under the test pushes the time-indexed
    cycle and the clone of clean walks survive less often than the stabilised expert, DAgger more often
    than the clean clone. The solution's cells run with the hidden tests' grading parameters (the video
    and check cells left out)."""
    import importlib.util

    from conftest import REPO

    from labkit import contract

    spec = importlib.util.spec_from_file_location("hidden02", REPO / "tests/autograder/02_imitation_walking.py")
    hidden = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(hidden)
    nb = contract.read(REPO / "solutions/02_imitation_walking.ipynb")
    ns = {"__name__": "__main__"}
    monkeypatch.setenv("MPLBACKEND", "Agg")  # not os.environ: later tests start kernels that inherit it
    for cell in nb.cells:
        if cell.cell_type != "code" or cell.source.startswith("check(") or "video_html(clip" in cell.source:
            continue
        exec(compile(cell.source, "solution cell", "exec"), ns)
        if "parameters" in cell.metadata.get("tags", []):
            ns.update(hidden.GRADING_PARAMETERS)
    survived = {name: points[-1][1] for name, points in ns["tables"][0].items()}
    expert, open_loop = (
        ns["ceilings"]["stabilised expert (the labeller)"],
        ns["ceilings"]["time-indexed cycle (open loop)"],
    )
    assert open_loop < expert and survived["BC, clean demos"] < expert
    assert survived["DAgger"] > survived["BC, clean demos"]


def test_clean_demonstrations_differ_only_with_the_experts_noise():
    """The simulator is deterministic: two clean expert walks are the same walk. With execution noise they
    differ, their labels stay the expert's noise-free targets in the visited states, and a seed repeats them."""
    from labkit.humanoid.pushes import _default_expert, demonstrations, expert_labels

    stab = _default_expert()
    steps, obs, labels = demonstrations(2, None, stab)
    half = len(obs) // 2
    np.testing.assert_array_equal(obs[:half], obs[half:])
    steps, obs, labels = demonstrations(2, None, stab, noise=0.002, seed=3)
    assert not np.allclose(obs[:half], obs[half:])
    np.testing.assert_allclose(labels, expert_labels(steps, obs, stab), atol=1e-12)
    np.testing.assert_array_equal(obs, demonstrations(2, None, stab, noise=0.002, seed=3)[1])
    assert not np.array_equal(obs, demonstrations(2, None, stab, noise=0.002, seed=4)[1])
    assert np.abs(obs[:, 1:3]).max() < 0.1  # still clean: tilts of a few hundredths of a rad


def test_the_toy_shows_covariate_shift():
    """§5's toy: the clone of clean runs falls after most kicks however many runs it has; DAgger's clone
    survives almost all of them within a few rounds; the expert survives every one."""
    from labkit.humanoid import toy

    test = toy.kicks(np.random.default_rng(123), 200)
    assert toy.survival(toy.expert, test) == 1.0
    for seed in range(3):
        assert max(s for _, s in toy.bc_curve(8, test, seed)) < 0.2
        assert toy.dagger_curve(7, test, seed)[-1][1] >= 0.95


def test_push_set_is_a_pure_function_of_its_seed():
    from labkit.humanoid.pushes import PushConfig, push_set

    a, b, c = push_set(3), push_set(3), push_set(4)
    assert a == b and a != c and len(a) == PushConfig().n_pushes
    for p in a:
        magnitude = float(np.hypot(*p.force))
        assert 2.0 - 1e-9 <= magnitude <= 10.0 + 1e-9 and p.duration == 0.1


def test_walk_records_what_the_policy_saw_and_the_expert_labels_any_state():
    """The expert driving: its recorded actions are its own labels; a learner's states get the expert's
    feedback on their (different) attitude; the time-indexed walker ignores the attitude."""
    from labkit.humanoid.pushes import _default_expert, expert_labels, push_set, time_indexed, walk

    stab, push = _default_expert(), push_set(0)[0]
    w = walk(None, push, stab)
    assert w.obs.shape == (len(w.steps), 5) and w.action.shape == (len(w.steps), 20)
    assert w.steps[0] == stab.k_begin and np.all(np.diff(w.steps) == 1)
    np.testing.assert_allclose(expert_labels(w.steps, w.obs, stab), w.action, atol=1e-12)
    gait = time_indexed(stab)
    tilted = w.obs[50].copy()
    tilted[1:] += 0.1
    assert np.allclose(gait(tilted), gait(w.obs[50]))
    assert not np.allclose(expert_labels([w.steps[50]], [tilted], stab), w.action[50])


def test_the_stabilised_expert_survives_pushes_the_time_indexed_gait_does_not():
    from labkit.humanoid.pushes import _default_expert, push_set, survival, time_indexed

    stab = _default_expert()
    pushes = push_set(7)  # measured: the expert survives 75 %, the open-loop cycle 50 %
    expert, open_loop = survival(None, pushes, stab), survival(time_indexed(stab), pushes, stab)
    assert expert >= 0.7 and open_loop <= expert - 0.2
