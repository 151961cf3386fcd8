"""The thesis-control experiment writes its six figures and a summary from the command line."""

from __future__ import annotations

import numpy as np

from cocarry.cli import main
from cocarry.experiments import thesis_control


def test_experiment_writes_figures(tmp_path):
    rc = main(["experiment", "thesis-control", "--out", str(tmp_path), "--duration", "2.5"])
    assert rc == 0
    for name in ("fig4_3_wrench", "fig4_4_compliant_pose", "fig4_5_joints", "fig4_7_ik_joints",
                 "fig4_8_pd_joints", "fig4_9_ee_pose"):
        assert (tmp_path / f"{name}.png").stat().st_size > 10_000
    assert "end-effector vs compliant" in (tmp_path / "thesis_control.md").read_text()


def test_admittance_test_joints_realise_the_compliant_pose():
    from cocarry.control._math import quat_to_mat
    from cocarry.robot import ur10e

    t, w, pos, quat, joints = thesis_control.run_admittance_test(duration=2.2)
    for i in range(0, len(t), 100):
        T = ur10e.forward_kinematics(joints[i])
        np.testing.assert_allclose(T[:3, 3], pos[i], atol=1e-8)
        np.testing.assert_allclose(T[:3, :3], quat_to_mat(quat[i]), atol=1e-8)
