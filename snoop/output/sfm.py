"""How the outputs show a structure-from-motion block (a COLMAP sparse model): the
images by name with their COLMAP ids, the cameras' adjusted intrinsics, the gauge.
Image points are named the COLMAP way in every listing: image name and point3D id
(:class:`snoop.data.sfm.SfMKind`); the JSON adds the image id."""
from __future__ import annotations

import numpy as np

from snoop.output.presenter import Presenter


def _sfm(model):
    return model.base_model


class SfMPresenter(Presenter):
    """The JSON's ``final.images``, ``final.cameras`` and ``final.gauge``; ``image_id`` on
    every elimination; the adjusted intrinsics in ``snoop adjust``."""

    def model_json(self, model, result) -> dict:
        m = _sfm(model)
        qvec, tvec = m.adjusted_poses(result.x)
        centres = m.projection_centres(result.x)
        images = [{"id": int(i), "name": name, "camera_id": int(m.case.images[int(i)].camera_id),
                   "qvec": [float(v) for v in q], "tvec": [float(v) for v in t], "centre": [float(v) for v in c]}
                  for i, name, q, t, c in zip(m.image_ids, m.image_names, qvec, tvec, centres)]
        cameras = []
        sig = _reduced_sigmas(model, result)
        for cid, params, index in zip(m.camera_ids, m.intrinsics(result.x), m.camera_index):
            cam = m.case.cameras[cid]
            cameras.append({"id": int(cid), "model": cam.model, "width": int(cam.width), "height": int(cam.height),
                            "params": [float(v) for v in params],
                            "sigmas": [float(sig[j]) if j >= 0 else 0.0 for j in index]})
        g1, g2, comp = m.gauge_images
        return {"images": images, "cameras": cameras,
                "gauge": {"fixed_image": g1, "scale_image": g2, "scale_component": "t" + comp},
                "points3D_not_adjustable": [int(p) for p in m.unusable_points]}

    def elimination_fields(self, model, elimination) -> dict:
        return {"image_id": _sfm(model).image_id_of.get(str(elimination.group)), "point3D_id": int(elimination.point)}

    def adjust_tables(self, model, result) -> list:
        from rich.table import Table
        m = _sfm(model)
        sig = _reduced_sigmas(model, result)
        table = Table(title="adjusted cameras (intrinsics in px; +- a posteriori)")
        table.add_column("camera", justify="left")
        table.add_column("model", justify="left")
        table.add_column("parameters", justify="left")
        for cid, params, index in zip(m.camera_ids, m.intrinsics(result.x), m.camera_index):
            cam = m.case.cameras[cid]
            names = _param_names(cam.model)
            shown = [f"{n} {v:.6g}" + (f" +- {sig[j]:.2g}" if j >= 0 else " (held)")
                     for n, v, j in zip(names, params, index)]
            table.add_row(str(cid), cam.model, ", ".join(shown))
        return [table]


def _param_names(model_name: str) -> tuple:
    from snoop.geometry.colmap_cameras import CAMERA_MODELS
    return CAMERA_MODELS[model_name].params


def _reduced_sigmas(model, result) -> np.ndarray:
    """A posteriori sigmas of the image and camera unknowns (NaN for the points: not needed
    here, and the cheapest part of Qxx to leave out)."""
    m = _sfm(model)
    u = len(m.parameters)
    out = np.full(u, np.nan)
    first_point = int(m.point_index[0, 0]) if len(m.point_index) else u
    idx = np.arange(first_point)
    if len(idx):
        q = result.normal_equations.qxx_pairs(idx, idx)
        s0 = result.sigma0_or_prior
        out[idx] = s0 * np.sqrt(np.maximum(q, 0.0))
    return out
