"""What a tactile-conditioned base policy sees of the contact once the object sits turned in the hand.

A base policy that reads the tactile image (FM w/T, ACT or Diffusion with a
tactile camera feature) learned it from canonical grasps only. An object turned
by theta in the hand shows a contact turned by theta: an input the policy never
saw. The wrist correction does not change that (the sensor turns with the
gripper), so with `tactile_view="canonical"` the wrapper hands the base policy
the tactile image with the contact turned back by the current estimate: about
the pad centre (the image centre, where the finger normal through the TCP meets
the gel), by yaw_sign * alpha_t in the sensor frame (docs/frames.md: alpha_t =
-theta, counter-clockwise positive as the image is shown).

Only the contact is turned, not the sensor, and its shading is turned with it:

1. With the no-contact background known (the corrector's reconstructor has
   it), the contact's colour change D = frame - background is turned, and the
   background added back. Turning the whole frame would turn the gel's fixed
   LED shading with it.
2. A GelSight's colour change is, to first order, linear in the surface
   gradient g = (nx, ny) / nz (photometric stereo: D ~ J g, J a 3 x 2 matrix
   fixed by the LEDs). A contact turned by phi has its gradients turned by
   phi too, so its colours are J R(phi) J^+ D, not D: with the frame's normal
   map (the corrector reconstructed it anyway) J is fitted on the contact
   pixels by least squares and applied to the turned change; what J does not
   explain is kept as it is.

A base policy fed normal maps instead of RGB (`tactile_view_input="normals"`) gets
its map turned exactly: grid and vectors (geometry.vector_field).

Measured on the Straw task's straws (the FM w/T encoder's 8 features of the
30 x 40 thumbnail, distance to the canonical frame's at 20 / 35 deg; the other
straw's canonical frame is 0.93 away): raw 0.67 / 0.56, whole frame turned
0.08 / 0.12, contact turned 0.03-0.07 / 0.06-0.16, contact and shading turned
0.01-0.05 / 0.01-0.11. Pixels turned in from outside the image take the edge
values. The raw frame still goes to the corrector, and the input batch is never
modified.
"""
from __future__ import annotations

import math

import cv2
import numpy as np

from equitac_sdk.errors import FrameDtypeError, FrameShapeError, InputError
from equitac_sdk.geometry.vector_field import rotate_vector_field


def turn_back_image(image: np.ndarray, angle_rad: float) -> np.ndarray:
    """(H, W) or (H, W, C) image turned by angle_rad about its centre (counter-clockwise as shown); new array.

    Same dtype; edge pixels replicated into the corners.
    """
    img = np.asarray(image)
    if img.ndim not in (2, 3) or min(img.shape[:2]) < 2:
        raise FrameShapeError(f"tactile image has shape {img.shape}; expected (H, W) or (H, W, C)")
    if isinstance(angle_rad, bool) or not isinstance(angle_rad, (int, float, np.integer, np.floating)) \
            or not math.isfinite(float(angle_rad)):
        raise InputError(f"turn angle {angle_rad!r:.40}; expected finite radians")
    if angle_rad == 0.0:
        return img.copy()
    h, w = img.shape[:2]
    M = cv2.getRotationMatrix2D(((w - 1) / 2.0, (h - 1) / 2.0), math.degrees(float(angle_rad)), 1.0)
    work = img if img.dtype in (np.uint8, np.float32) else img.astype(np.float32)
    out = cv2.warpAffine(np.ascontiguousarray(work), M, (w, h), flags=cv2.INTER_LINEAR,
                         borderMode=cv2.BORDER_REPLICATE)
    if out.ndim == 2 and img.ndim == 3:
        out = out[..., None]
    return out.astype(img.dtype, copy=False)


#: contact pixels needed to fit the shading matrix J (fewer: the change is turned without re-shading)
MIN_SHADING_PX = 50


def shading_matrix(delta: np.ndarray, normals: np.ndarray, mask: np.ndarray, stride: int = 2) -> np.ndarray | None:
    """J (C, 2) of delta ~ J g over the contact pixels, g = (nx, ny) / nz (sensor frame); None if too few pixels.

    Fitted on every `stride`-th pixel each way (a 3 x 2 fit needs far fewer than a contact has).
    """
    m = np.asarray(mask, dtype=bool)[::stride, ::stride]
    if int(m.sum()) < MIN_SHADING_PX:
        return None
    n = np.asarray(normals)[::stride, ::stride][m].astype(np.float64)
    g = n[:, :2] / np.maximum(n[:, 2:3], 1e-3)
    J, *_ = np.linalg.lstsq(g, np.asarray(delta)[::stride, ::stride][m].astype(np.float64), rcond=None)
    return J.T


def reshade_matrix(J: np.ndarray, angle_rad: float) -> np.ndarray:
    """(C, C) colour map of a contact turned by angle_rad: J R J^+ on J's range, the identity off it."""
    c, s = np.cos(angle_rad), np.sin(angle_rad)
    R = np.array([[c, -s], [s, c]])
    Jp = np.linalg.pinv(J)
    return J @ R @ Jp + (np.eye(J.shape[0]) - J @ Jp)


def turn_back_contact(image: np.ndarray, angle_rad: float, background: np.ndarray | None,
                      normal_map=None) -> np.ndarray:
    """background + reshade(turn(image - background)): the contact turned with its shading (new array).

    image: (H, W, C) any dtype; background: (h, w, C) uint8 RGB (resized to H x W
    and scaled to [0, 1] when the image is float in [0, 1]), or None: the whole
    image is turned. normal_map: the frame's NormalMap (any size), or None: the
    change is turned without re-shading.
    """
    img = np.asarray(image)
    if background is None:
        return turn_back_image(img, angle_rad)
    bg = np.asarray(background, dtype=np.float32)
    if bg.ndim != 3 or img.ndim != 3 or bg.shape[2] != img.shape[2]:
        raise FrameShapeError(f"background has shape {bg.shape} for a tactile image of shape {img.shape}; expected "
                              "(h, w, C) with the image's C")
    h, w = img.shape[:2]
    if bg.shape[:2] != (h, w):
        bg = np.asarray(cv2.resize(bg, (w, h), interpolation=cv2.INTER_AREA), dtype=np.float32)
    if np.issubdtype(img.dtype, np.floating) and float(np.max(img, initial=0.0)) <= 1.0:
        bg = bg / np.float32(255.0)
    delta = img.astype(np.float32)
    delta -= bg
    turned = turn_back_image(delta, angle_rad)
    if normal_map is not None:
        normals, mask = np.asarray(normal_map.normals), np.asarray(normal_map.contact_mask)
        if normals.shape[:2] != (h, w):
            normals = cv2.resize(normals, (w, h), interpolation=cv2.INTER_LINEAR)
            mask = cv2.resize(mask.astype(np.uint8), (w, h), interpolation=cv2.INTER_NEAREST) > 0
        J = shading_matrix(delta, normals, mask)
        if J is not None:
            M = reshade_matrix(J, angle_rad).astype(np.float32)
            turned = np.asarray(cv2.transform(turned, M) if turned.shape[2] <= 4 else turned @ M.T, dtype=np.float32)
    turned += bg
    if np.issubdtype(img.dtype, np.integer):
        info = np.iinfo(img.dtype)
        np.clip(np.rint(turned, out=turned), info.min, info.max, out=turned)
    return turned.astype(img.dtype)


def canonical_tactile_batch(images, angles_rad, channels_first: bool | None = None, backgrounds=None,
                            normal_maps=None, kind: str = "rgb"):
    """A batch of tactile images (B, H, W, C) or (B, C, H, W), numpy or torch, each contact turned back by its angle.

    angles_rad: (B,) sensor-frame turn per element (None or 0: unchanged).
    backgrounds: (B,) no-contact frames (H, W, 3) uint8 or None; normal_maps: (B,) each
    frame's NormalMap or None (turn_back_contact). kind "normals": the images are
    normal maps (sensor frame, x right, y up): grid and vectors are turned
    (geometry.vector_field.rotate_vector_field, flat outside), no background or shading.
    channels_first: None guesses from the shape (C in 1..4 in front); returns
    the same type, dtype, device and layout; the input is never modified.
    """
    is_torch = hasattr(images, "detach")
    arr = images.detach().cpu().numpy() if is_torch else np.asarray(images)
    if arr.ndim != 4:
        raise FrameShapeError(f"tactile batch has shape {arr.shape}; expected (B, H, W, C) or (B, C, H, W)")
    angles = list(angles_rad)
    if kind not in ("rgb", "normals"):
        raise InputError(f"tactile view kind {kind!r}; expected 'rgb' or 'normals'")
    if len(angles) != arr.shape[0]:
        raise InputError(f"{len(angles)} angles for a batch of {arr.shape[0]} tactile images; expected one each")
    cf = (arr.shape[1] <= 4 < arr.shape[-1]) if channels_first is None else bool(channels_first)
    bgs = [None] * len(angles) if backgrounds is None else list(backgrounds)
    nms = [None] * len(angles) if normal_maps is None else list(normal_maps)
    if len(bgs) != len(angles) or len(nms) != len(angles):
        raise InputError(f"{len(bgs)} backgrounds and {len(nms)} normal maps for a batch of {len(angles)}; expected "
                         "one each (or None)")
    if kind == "normals" and not np.issubdtype(arr.dtype, np.floating):
        raise FrameDtypeError(f"tactile view of normal maps got dtype {arr.dtype}; expected float unit normals "
                              "(tactile_view_input='rgb' for camera frames)")
    out = arr.copy()
    for b, angle in enumerate(angles):
        if angle is None or angle == 0.0:
            continue
        hwc = np.moveaxis(arr[b], 0, -1) if cf else arr[b]
        if kind == "normals":
            turned = rotate_vector_field(hwc, float(angle)).astype(hwc.dtype)
        else:
            turned = turn_back_contact(hwc, float(angle), bgs[b], nms[b])
        out[b] = np.moveaxis(turned, -1, 0) if cf else turned
    if is_torch:
        import torch

        return torch.as_tensor(out, dtype=images.dtype, device=images.device)
    return out
