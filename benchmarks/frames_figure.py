"""The figure of the docs' robot page (like the paper's Fig. 1): the frames of the handover scene.

Left: an overview of the scene with the world, camera, object and gripper frames drawn in (X red, Y green,
Z blue). Right: the RGB-D camera's image with the detected rotated box, its centre (C_x, C_y) and the angle theta.

    python -m benchmarks.frames_figure

Writes docs/img/frames.png.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import cv2
import mujoco
import numpy as np

from robot_envs import CupHandoverScene, SceneConfig
from robot_envs.perception import CameraIntrinsics, CupPose, perceive, project
from robot_envs.scene import look_at_quat

OUT = Path(__file__).resolve().parent.parent / "docs" / "img" / "frames.png"
COLOURS = ((0, 0, 230), (0, 170, 0), (230, 60, 0))  # BGR: X red, Y green, Z blue


def _px(p: np.ndarray) -> tuple[int, int]:
    return int(np.rint(p[0])), int(np.rint(p[1]))


def draw_frame(
    img: np.ndarray, k: CameraIntrinsics, t: np.ndarray, origin: np.ndarray, rot: np.ndarray, length: float, label: str
) -> None:
    pts = project(np.vstack([origin, origin + length * rot.T]), k, t)[:, :2]
    o = _px(pts[0])
    for axis in range(3):
        cv2.arrowedLine(img, o, _px(pts[axis + 1]), COLOURS[axis], 2, tipLength=0.2)
    cv2.putText(img, label, (o[0] + 6, o[1] - 6), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (20, 20, 20), 1, cv2.LINE_AA)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seed", type=int, default=2001)
    parser.add_argument("--out", type=Path, default=OUT)
    args = parser.parse_args()
    env = CupHandoverScene(SceneConfig())
    env.reset(seed=args.seed)
    pose = perceive(env, use_roi=False)
    # the overview: robosuite's "frontview" camera moved to look at the robot, cup and Kinect from the front right
    m, d = env.sim.model._model, env.sim.data._data
    cam_id = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_CAMERA, "frontview")
    eye, target = np.array([1.25, -1.55, 1.85]), np.array([-0.15, -0.25, 1.0])
    m.cam_pos[cam_id] = eye
    m.cam_quat[cam_id] = look_at_quat(eye, target)
    m.cam_fovy[cam_id] = 50.0
    mujoco.mj_forward(m, d)
    w, h = 640, 480
    overview = np.ascontiguousarray(env.sim.render(w, h, camera_name="frontview")[::-1, :, ::-1])
    k_over = CameraIntrinsics.from_fovy(50.0, w, h)
    t_over = np.eye(4)
    t_over[:3, :3] = d.cam_xmat[cam_id].reshape(3, 3) @ np.diag([1.0, -1.0, -1.0])
    t_over[:3, 3] = d.cam_xpos[cam_id]
    t_cam = env.camera_to_world()
    draw_frame(overview, k_over, t_over, np.array([0.0, 0.0, 0.0]), np.eye(3), 0.3, "world {Ow}")
    draw_frame(overview, k_over, t_over, t_cam[:3, 3], t_cam[:3, :3], 0.15, "camera {Oc}")
    draw_frame(overview, k_over, t_over, env.cup_position, env.cup_rotation, 0.1, "object {Oo}")
    draw_frame(overview, k_over, t_over, env.eef_position, env.eef_rotation, 0.1, "gripper {Os}")
    # the camera's own image with the box, centre and angle
    frame = env.rgbd_renderer.render()
    view = np.ascontiguousarray(frame.rgb[:, :, ::-1])
    if isinstance(pose, CupPose):
        cv2.polylines(view, [np.round(pose.box.corners).astype(np.int32)], True, (0, 0, 230), 1, cv2.LINE_AA)
        c = np.array(pose.center)
        cv2.circle(view, _px(c), 2, (0, 200, 0), -1)
        cv2.line(view, _px(c), _px(c - [0.0, 40.0]), (120, 120, 120), 1)
        tip = c + 40 * pose.box.axis
        cv2.line(view, _px(c), _px(tip), (0, 170, 0), 1, cv2.LINE_AA)
        text = f"(Cx, Cy) = ({c[0]:.1f}, {c[1]:.1f}), theta = {pose.angle_deg:.1f} deg"
        cv2.putText(view, text, (10, 470), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (255, 255, 255), 1, cv2.LINE_AA)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    cv2.imwrite(str(args.out), np.hstack([overview, view]))
    env.close()
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
