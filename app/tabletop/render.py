"""Small PNG renders of the scene with PyBullet's TinyRenderer (CPU, headless).

    png = render_png(env)          # bytes of a 320 x 240 PNG (env: a TabletopEnv)
"""

from __future__ import annotations

import io

import numpy as np
from PIL import Image

from app.tabletop.pybullet_quiet import pybullet as p

IMAGE_WIDTH_PX = 320
IMAGE_HEIGHT_PX = 240
CAMERA_EYE_M = (0.0, -1.25, 0.75)  # in front of the table, looking back at the robot
CAMERA_TARGET_M = (0.0, -0.45, 0.0)
CAMERA_FOV_DEG = 50.0


def render_rgb(env, width: int = IMAGE_WIDTH_PX, height: int = IMAGE_HEIGHT_PX) -> np.ndarray:
    """The scene as an (height, width, 3) uint8 array."""
    view = p.computeViewMatrix(CAMERA_EYE_M, CAMERA_TARGET_M, [0, 0, 1],
                               physicsClientId=env.client)
    proj = p.computeProjectionMatrixFOV(CAMERA_FOV_DEG, width / height, 0.05, 5.0,
                                        physicsClientId=env.client)
    _, _, rgba, _, _ = p.getCameraImage(width, height, view, proj, renderer=p.ER_TINY_RENDERER,
                                        flags=p.ER_NO_SEGMENTATION_MASK,
                                        physicsClientId=env.client)
    return np.asarray(rgba, dtype=np.uint8).reshape(height, width, 4)[:, :, :3]


def encode_png(rgb: np.ndarray) -> bytes:
    buf = io.BytesIO()
    Image.fromarray(rgb, "RGB").save(buf, format="PNG", optimize=False)
    return buf.getvalue()


def render_png(env, width: int = IMAGE_WIDTH_PX, height: int = IMAGE_HEIGHT_PX) -> bytes:
    return encode_png(render_rgb(env, width, height))
