"""The reconstruction's report: a typed record, ``report.json`` and ``report.md``."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path

from tubeaug.io import atomic_write_text, read_json, write_json
from tubeaug.reconstruction.summaries import (
    PathSummary,
    ReportFiles,
    SfmSummary,
    StageSeconds,
    StagesResumed,
    StereoSummary,
    SurfaceSummary,
    ViewErrors,
)
from tubeaug.tables import markdown_table


@dataclass(frozen=True)
class ReconstructionReport:
    """What was reconstructed and how well (see :mod:`tubeaug.reconstruction.evaluate`).

    Attributes:
        out_dir: the output folder.
        mesh: the OBJ (with its MTL and PNG beside it), loadable by
            ``tubeaug.vision.worlds.meshfile.load_mesh_world(WorldConfig(source=mesh))``.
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
        stage_seconds: wall time per stage [s] (of the run that produced it).
        resumed: per resumable stage, whether it was reused from an earlier run.
        total_seconds: wall time of this call [s].
        sfm: the structure-from-motion summary (features, points, reprojection error, Sim3).
        stereo: stereo pairs and the fraction of valid depth pixels.
        surface: triangles after marching cubes and after decimation, components, area [m^2].
        files: other written files (contact sheet, report) relative to ``out_dir``.
        load_average: the machine's 1-minute load average at the start and end.
        accuracy_median_m, accuracy_p90_m: distance of the mesh to the true surface [m] (None
            without a true world); completeness: fraction of the seen true surface within
            ``completeness_tolerance_m`` of the mesh.
        reference_views, tube_views: photometric errors of policy-camera views along the
            reference and at tube samples; None when not evaluated.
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
    stage_seconds: StageSeconds
    resumed: StagesResumed
    total_seconds: float
    sfm: SfmSummary
    stereo: StereoSummary
    surface: SurfaceSummary
    files: ReportFiles
    load_average: tuple[float, float]
    accuracy_median_m: float | None = None
    accuracy_p90_m: float | None = None
    completeness: float | None = None
    completeness_tolerance_m: float | None = None
    reference_views: ViewErrors | None = None
    tube_views: ViewErrors | None = None

    def write(self, out_dir: Path, path: PathSummary | None = None) -> tuple[Path, Path]:
        """Write ``report.json`` and ``report.md`` into ``out_dir`` (atomically); ``path``: the
        reconstruction path, tabled in ``report.md`` when it is not ``"mapping"``."""
        out_dir = Path(out_dir)
        js = write_json(out_dir / self.files.report_json, self)
        md = atomic_write_text(out_dir / self.files.report_md, markdown(self, path))
        return js, md

    @classmethod
    def read(cls, path: str | Path) -> ReconstructionReport:
        """The report stored at ``path`` (a ``report.json``, or the folder holding one).

        Raises:
            ConfigError: no such file, invalid JSON, or a record of another schema.
        """
        path = Path(path)
        return read_json(path / "report.json" if path.is_dir() else path, cls)


def _f(value: float | None, fmt: str = "{:.3f}") -> str:
    return "n/a" if value is None else fmt.format(value)


def _views_rows(name: str, views: ViewErrors) -> list[list[str]]:
    rows = [[f"{name} views ({views.views}): grey MAE all / non-white, white fraction (true)",
             f"{views.mae_grey:.1f} / {_f(views.mae_grey_nonwhite, '{:.1f}')}, "
             f"{views.white_fraction:.3f} ({views.white_fraction_true:.3f})"]]
    if views.white_fraction_seen_by_demo is not None:
        rows.append([f"{name} views: white although a demonstration image saw it",
                     f"{views.white_fraction_seen_by_demo:.3f}"])
    return rows


def path_lines(path: PathSummary) -> list[str]:
    """The reconstruction path, why the earlier ones were left and the priors' planes."""
    lines = [f"Reconstruction path: **{path.path}** (incremental mapping could not register "
             "the images; the estimated poses were used instead).", ""]
    lines += [f"* {reason}" for reason in path.reasons]
    if path.priors is not None:
        p = path.priors
        rows = [[s.name, f"{s.position_m:.3f}", s.source, s.points] for s in p.planes]
        lines += ["", f"Priors: walls {p.wall_height_m:g} m high, {p.sparse_points} sparse "
                      f"points, image contrast {p.image_contrast:.1f} grey levels.", "",
                  markdown_table(["plane", "at [m]", "from", "points"], rows, rule=" --- ")]
    return [*lines, ""]


def markdown(r: ReconstructionReport, path: PathSummary | None = None) -> str:
    """A human-readable summary of the report (and of a fallback ``path``, when one was
    taken)."""
    sim3_inliers = "n/a" if r.sfm.sim3_inliers is None else r.sfm.sim3_inliers
    rows = [
        ["registered images", f"{r.registered} / {r.images} ({r.registered_fraction:.1%})"],
        ["camera-centre error median / max [m]",
         f"{_f(r.camera_centre_error_median_m, '{:.4f}')} / "
         f"{_f(r.camera_centre_error_max_m, '{:.4f}')}"],
        ["SfM points, reprojection error [px]",
         f"{r.sfm.points}, {_f(r.sfm.reprojection_error_px)}"],
        ["Sim3 scale, inliers", f"{_f(r.sfm.sim3_scale, '{:.4f}')}, {sim3_inliers}"],
        ["stereo pairs, valid depth pixels",
         f"{r.stereo.pairs}, {_f(r.stereo.valid_depth_fraction, '{:.1%}')}"],
        ["triangles after marching cubes, written",
         f"{r.surface.triangles_marching_cubes}, {r.triangles}"],
        ["accuracy median / p90 [m]",
         f"{_f(r.accuracy_median_m, '{:.4f}')} / {_f(r.accuracy_p90_m, '{:.4f}')}"],
        [f"completeness (within {_f(r.completeness_tolerance_m, '{:.2f}')} m)",
         _f(r.completeness)],
        [f"coverage of the {r.footprint_source} footprint", f"{r.coverage:.3f}"],
    ]
    for name, views in (("reference", r.reference_views), ("tube-sample", r.tube_views)):
        if views is not None:
            rows += _views_rows(name, views)
    resumed = dataclasses.asdict(r.resumed)
    stages = [[k, f"{v:.1f}", resumed.get(k, False)]
              for k, v in dataclasses.asdict(r.stage_seconds).items()]
    lines = [
        "# Reconstruction report", "",
        f"Mesh: `{Path(r.mesh).name}` ({r.triangles} triangles, texture {r.texture_size}^2, "
        f"{r.texture_seen_fraction:.1%} of its mesh texels seen).", "",
        *(path_lines(path) if path is not None and path.path != "mapping" else []),
        markdown_table(["quantity", "value"], rows, rule=" --- "), "",
        markdown_table(["stage", "seconds", "resumed"], stages, rule=" --- ")]
    lines += ["", f"Total wall time of this run: {r.total_seconds:.1f} s; load average "
                  f"{r.load_average[0]:.1f} at the start, {r.load_average[1]:.1f} at the end.", ""]
    if r.files.contact_sheet is not None:
        lines += [f"![true (left) and reconstructed (right) views]({r.files.contact_sheet})", ""]
    return "\n".join(lines)
