"""The reconstruction's report: a typed record, ``report.json`` and ``report.md``."""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass, field
from pathlib import Path

from tubeaug.reconstruction.stages import atomic_path, save_json


@dataclass(frozen=True)
class ReconstructionReport:
    """What was reconstructed and how well (see :mod:`tubeaug.reconstruction.evaluate`).

    Attributes:
        out_dir: the output folder.
        mesh: the OBJ (with its MTL and PNG beside it), loadable by
            ``tubeaug.vision.meshfile.load_mesh_world(WorldConfig(source=mesh))``.
        images: input images.
        registered: images with a recovered pose.
        registered_fraction: registered / images.
        camera_centre_error_median_m: median distance of aligned to true camera centres [m]
            (None without true poses); camera_centre_error_max_m: its maximum.
        triangles: triangles of the written mesh.
        texture_size: side of its square texture [texels].
        texture_seen_fraction: fraction of the texels on the mesh that some image saw.
        coverage: covered fraction of the flight footprint on the floor.
        footprint_source: "reference" (the evaluation's reference states and policy camera) or
            "demonstration" (the estimated poses and the demonstration's camera).
        accuracy_median_m, accuracy_p90_m: distance of the mesh to the true surface [m] (None
            without a true world); completeness: fraction of the seen true surface within
            ``completeness_tolerance_m`` of the mesh.
        reference_views, tube_views: photometric errors of policy-camera views (mae_grey,
            mae_grey_nonwhite, white_fraction, white_fraction_true, views, and with true poses
            white_fraction_seen_by_demo: white pixels whose true surface some demonstration image
            saw); None when not evaluated.
        stage_seconds: wall time per stage [s] (of the run that produced it).
        resumed: per stage, whether it was reused from an earlier run.
        total_seconds: wall time of this call [s].
        sfm: the structure-from-motion summary (features, points, reprojection error, Sim3).
        stereo: stereo pairs and the fraction of valid depth pixels.
        surface: triangles after marching cubes and after decimation, components, area [m^2].
        files: other written files (contact sheet, report) relative to ``out_dir``.
        load_average: the machine's 1-minute load average at the start and end.
    """

    out_dir: str
    mesh: str
    images: int
    registered: int
    registered_fraction: float
    camera_centre_error_median_m: float | None
    camera_centre_error_max_m: float | None
    triangles: int
    texture_size: int
    texture_seen_fraction: float
    coverage: float
    footprint_source: str
    accuracy_median_m: float | None = None
    accuracy_p90_m: float | None = None
    completeness: float | None = None
    completeness_tolerance_m: float | None = None
    reference_views: dict | None = None
    tube_views: dict | None = None
    stage_seconds: dict = field(default_factory=dict)
    resumed: dict = field(default_factory=dict)
    total_seconds: float = 0.0
    sfm: dict = field(default_factory=dict)
    stereo: dict = field(default_factory=dict)
    surface: dict = field(default_factory=dict)
    files: dict = field(default_factory=dict)
    load_average: tuple[float, float] = (0.0, 0.0)

    def to_dict(self) -> dict:
        """The report as plain JSON-serialisable data."""
        return dataclasses.asdict(self)

    def to_json(self) -> str:
        """The report as indented JSON."""
        return json.dumps(self.to_dict(), indent=2, sort_keys=True)

    def write(self, out_dir: Path) -> tuple[Path, Path]:
        """Write ``report.json`` and ``report.md`` into ``out_dir`` (atomically)."""
        out_dir = Path(out_dir)
        js = save_json(out_dir / "report.json", self.to_dict())
        md = out_dir / "report.md"
        with atomic_path(md) as tmp:
            tmp.write_text(markdown(self))
        return js, md


def _f(value: float | None, fmt: str = "{:.3f}") -> str:
    return "n/a" if value is None else fmt.format(value)


def markdown(r: ReconstructionReport) -> str:
    """A human-readable summary of the report."""
    lines = [
        "# Reconstruction report", "",
        f"Mesh: `{Path(r.mesh).name}` ({r.triangles} triangles, texture {r.texture_size}^2, "
        f"{r.texture_seen_fraction:.1%} of its mesh texels seen).", "",
        "| quantity | value |", "| --- | --- |",
        f"| registered images | {r.registered} / {r.images} ({r.registered_fraction:.1%}) |",
        f"| camera-centre error median / max [m] | {_f(r.camera_centre_error_median_m, '{:.4f}')}"
        f" / {_f(r.camera_centre_error_max_m, '{:.4f}')} |",
        f"| SfM points, reprojection error [px] | {r.sfm.get('points', 'n/a')}, "
        f"{_f(r.sfm.get('reprojection_error_px'))} |",
        f"| Sim3 scale, inliers | {_f(r.sfm.get('sim3_scale'), '{:.4f}')}, "
        f"{r.sfm.get('sim3_inliers', 'n/a')} |",
        f"| stereo pairs, valid depth pixels | {r.stereo.get('pairs', 'n/a')}, "
        f"{_f(r.stereo.get('valid_depth_fraction'), '{:.1%}')} |",
        f"| triangles after marching cubes, written | "
        f"{r.surface.get('triangles_marching_cubes', 'n/a')}, {r.triangles} |",
        f"| accuracy median / p90 [m] | {_f(r.accuracy_median_m, '{:.4f}')} / "
        f"{_f(r.accuracy_p90_m, '{:.4f}')} |",
        f"| completeness (within {_f(r.completeness_tolerance_m, '{:.2f}')} m) | "
        f"{_f(r.completeness)} |",
        f"| coverage of the {r.footprint_source} footprint | {r.coverage:.3f} |",
    ]
    for name, views in (("reference", r.reference_views), ("tube-sample", r.tube_views)):
        if views:
            lines.append(f"| {name} views ({views['views']}): grey MAE all / non-white, "
                         f"white fraction (true) | {views['mae_grey']:.1f} / "
                         f"{_f(views['mae_grey_nonwhite'], '{:.1f}')}, "
                         f"{views['white_fraction']:.3f} ({views['white_fraction_true']:.3f}) |")
            if "white_fraction_seen_by_demo" in views:
                lines.append(f"| {name} views: white although a demonstration image saw it | "
                             f"{views['white_fraction_seen_by_demo']:.3f} |")
    lines += ["", "| stage | seconds | resumed |", "| --- | --- | --- |"]
    lines += [f"| {k} | {v:.1f} | {r.resumed.get(k, False)} |" for k, v in r.stage_seconds.items()]
    lines += ["", f"Total wall time of this run: {r.total_seconds:.1f} s; load average "
                  f"{r.load_average[0]:.1f} at the start, {r.load_average[1]:.1f} at the end.", ""]
    if "contact_sheet" in r.files:
        lines += [f"![true (left) and reconstructed (right) views]({r.files['contact_sheet']})", ""]
    return "\n".join(lines)
