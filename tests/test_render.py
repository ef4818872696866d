"""Render: image sizes, pixel colours, embedded provenance, videos and GSD export."""

from __future__ import annotations

import json
import math
import os
import sys

import imageio.v2 as imageio
import imageio.v3 as iio
import numpy as np
import pytest

import taichi_grains as tg
from taichi_grains import analysis as an
from taichi_grains import render as rd
from taichi_grains.render import video as video_module
from taichi_grains.render.gsd_export import box_height
from taichi_grains.render.metadata import PNG_KEY, provenance_json, write_sidecar

RED = (255, 0, 0)


@pytest.fixture(scope="module")
def traj():
    config = tg.SimulationConfig(n_particles=60, duration=0.02, gamma=30.0)
    t = np.arange(config.n_frames) * config.frame_interval
    zc = config.amplitude * np.sin(config.angular_frequency * t)
    rng = np.random.default_rng(0)
    position = np.empty((t.shape[0], config.n_particles, 2))
    position[..., 0] = rng.uniform(0, config.width, (t.shape[0], config.n_particles))
    position[..., 1] = zc[:, None] + rng.uniform(config.radius, 6 * config.diameter,
                                                 (t.shape[0], config.n_particles))
    velocity = rng.normal(0, 0.1, position.shape)
    return tg.Trajectory(t, position, velocity, zc, config, {"backend": "synthetic"})


def _rgb(path):
    image = imageio.imread(path)
    return np.asarray(image)[..., :3]


def test_snapshot_has_the_requested_size_and_embeds_the_config(traj, tmp_path):
    path = rd.render_snapshot(traj, 3, tmp_path / "snap.png", figsize=(6.0, 2.0), dpi=100)
    assert str(path) == str(tmp_path / "snap.png")
    assert _rgb(path).shape == (200, 600, 3)
    meta = rd.read_png_metadata(path)
    config = tg.SimulationConfig.from_dict(meta["configs"][0]["config"])
    assert config == traj.config
    assert meta["configs"][0]["run"] == {"backend": "synthetic"}
    assert meta["figure"]["kind"] == "snapshot" and meta["figure"]["frames"] == [3]
    sidecar = tmp_path / "snap.json"
    assert sidecar.exists()
    assert json.loads(sidecar.read_text()) == meta


def _one_big_particle(x=6e-3, z=2.5e-3):
    config = tg.SimulationConfig(n_particles=1, diameter=4e-3, width=16e-3, height=5e-3,
                                 gamma=0.0)
    return config, np.array([[x, z]])


def test_a_particle_pixel_has_the_particle_colour(tmp_path):
    config, position = _one_big_particle()
    fig = rd.new_figure(figsize=(6.0, 3.0), dpi=100, layout=None)
    ax = fig.add_axes([0.1, 0.15, 0.85, 0.75])
    rd.draw_snapshot(ax, position, 0.0, config.width, config.height, config.diameter,
                     n_compartments=None, particle_color="red")
    fig.canvas.draw()
    path = rd.save_figure(fig, tmp_path / "one.png", config)
    image = _rgb(path)
    height_px = image.shape[0]

    def pixel(x_m, z_m):
        px, py = ax.transData.transform((x_m * 1e3, z_m * 1e3))
        return image[int(height_px - py), int(px)]

    np.testing.assert_array_equal(pixel(6e-3, 2.5e-3), RED)
    np.testing.assert_array_equal(pixel(6e-3 + 1.5e-3, 2.5e-3), RED)  # inside r = 2 mm
    np.testing.assert_array_equal(pixel(6e-3 + 2.6e-3, 2.5e-3), (255, 255, 255))  # outside
    np.testing.assert_array_equal(pixel(13e-3, 2.5e-3), (255, 255, 255))


def test_render_snapshot_draws_disks_to_scale(tmp_path):
    config, position = _one_big_particle()
    path = rd.render_snapshot(position, 0, tmp_path / "big.png", config=config,
                              particle_color="red", n_compartments=None,
                              figsize=(6.0, 3.0), dpi=100)
    image = _rgb(path)
    red = np.all(image == RED, axis=-1)
    rows, cols = np.nonzero(red)
    # a disk: as tall as it is wide, and filling pi/4 of its bounding box
    h, w = np.ptp(rows) + 1, np.ptp(cols) + 1
    assert abs(h - w) <= 2 and h > 20
    assert red.sum() == pytest.approx(math.pi / 4 * h * w, rel=0.08)


def test_periodic_images_of_a_particle_on_the_edge(tmp_path):
    config, position = _one_big_particle(x=0.5e-3)
    image = _rgb(rd.render_snapshot(position, 0, tmp_path / "edge.png", config=config,
                                    particle_color="red", n_compartments=None,
                                    figsize=(6.0, 3.0), dpi=100))
    cols = np.nonzero(np.all(image == RED, axis=-1))[1]
    # the disk is cut by x = 0 and reappears near x = L_x
    assert np.ptp(cols) > 0.6 * image.shape[1] * 0.5


def test_snapshot_stack_spectra_time_space_and_temperature(traj, tmp_path):
    dry = tg.Trajectory(traj.time, traj.position, traj.velocity, traj.container_z,
                        traj.config.replace(restitution=tg.DryRestitution()))
    out = rd.render_snapshots_stack([dry, traj], -1, tmp_path / "stack.png",
                                    figsize=(10.0, 3.0), dpi=80)
    assert _rgb(out).shape == (240, 800, 3)
    meta = rd.read_png_metadata(out)
    assert [c["label"] for c in meta["configs"]] == ["dry", "wet"]
    restitutions = [c["config"]["restitution"] for c in meta["configs"]]
    assert restitutions[0] != restitutions[1]

    t = np.arange(2000) / 3500.0
    z = np.sin(2 * np.pi * 70 * t) + 0.1 * np.sin(2 * np.pi * 70 / 3 * t)
    spectra = [an.power_spectrum(z, 3500.0), an.power_spectrum(z + 0.05 * np.cos(t), 3500.0)]
    out = rd.render_spectra(spectra, tmp_path / "spectra.png", 70.0, ["Γ = 28", "Γ = 30"],
                            half_window=5.0, figsize=(6.0, 4.0), dpi=50, sources=[traj, traj])
    assert _rgb(out).shape == (200, 300, 3)
    assert rd.read_png_metadata(out)["figure"]["inset"]["n"] == 3
    long = tg.Trajectory(np.arange(700) / 3500.0, np.zeros((700, 2, 2)) + z[:700, None, None],
                         np.zeros((700, 2, 2)), np.zeros(700), traj.config)
    out = rd.render_spectra_of([long], tmp_path / "spectra_traj.png", transient=0.0, dpi=40)
    assert rd.read_png_metadata(out)["configs"][0]["label"] == "Γ = 30"

    heights = an.compartment_com_height_of(traj)
    out = rd.render_time_space_of([traj, dry], tmp_path / "ts.png", zoom=(0.005, 0.01),
                                  figsize=(8.0, 5.0), dpi=50)
    assert _rgb(out).shape == (250, 400, 3)
    out = rd.render_time_space([heights], traj.time, tmp_path / "ts_arrays.png", ["wet"],
                               drive_frequency=70.0, width=traj.config.width, dpi=40)
    assert (tmp_path / "ts_arrays.json").exists()

    series = [an.rescaled_temperature_of(traj), an.rescaled_temperature_of(dry)]
    out = rd.render_temperature(traj.time, series, tmp_path / "temp.png", ("dry", "wet"),
                                figsize=(5.0, 3.0), dpi=60)
    assert _rgb(out).shape == (180, 300, 3)
    means = rd.read_png_metadata(out)["figure"]["means"]
    assert means["dry"]["mean"] == pytest.approx(np.nanmean(series[0]))
    out = rd.render_temperature_of([dry, traj], tmp_path / "temp_traj.png", transient=0.0,
                                   dpi=40)
    assert rd.read_png_metadata(out)["configs"][1]["label"] == "wet"


def test_rasteriser_fills_pi_r_squared_and_wraps_in_x():
    raster = rd.DiskRasterizer(width=0.016, height=0.005, diameter=0.002, width_px=320)
    assert raster.width_px == 320 and raster.height_px % 16 == 0
    r = raster.radius_px  # 20 px
    image = raster(np.array([[0.008, 0.0025]]))
    blue = np.all(image == rd.video.PARTICLE_RGB, axis=-1)
    assert blue.sum() == pytest.approx(math.pi * r**2, rel=0.02)
    col, row = raster.to_pixel(0.008, 0.0025)
    assert blue[int(row), int(col)]
    edge = np.all(raster(np.array([[0.0, 0.0025]])) == rd.video.PARTICLE_RGB, axis=-1)
    assert edge[:, :5].any() and edge[:, -5:].any()
    assert edge.sum() == pytest.approx(math.pi * r**2, rel=0.02)
    # walls: dark rows just below the bottom and just above the lid
    walls = np.all(image == rd.video.WALL_RGB, axis=-1).all(axis=1)
    assert walls.sum() == 4


def test_video_has_the_right_number_of_frames(traj, tmp_path):
    path = rd.render_video(traj, tmp_path / "run.mp4", fps=10, every=7, width_px=320)
    assert path.endswith("run.mp4")
    n_expected = len(range(0, traj.n_frames, 7))
    assert n_expected == 11
    reader = imageio.get_reader(path)
    try:
        assert reader.count_frames() == n_expected
        assert reader.get_data(0).shape[1] == 320
    finally:
        reader.close()
    assert (tmp_path / "run.mp4").stat().st_size > 0
    assert json.loads((tmp_path / "run.json").read_text())["figure"]["n_video_frames"] == 11


def test_gif_video_and_fallback(traj, tmp_path, monkeypatch):
    path = rd.render_video(traj.position[:10], tmp_path / "clip.gif", config=traj.config,
                           container_z=traj.container_z[:10], width_px=160)
    frames = iio.imread(path, index=None)
    assert frames.shape[0] == 10

    def broken(*args, **kwargs):
        raise OSError("no ffmpeg here")

    monkeypatch.setattr(video_module, "_write_mp4", broken)
    with pytest.warns(RuntimeWarning, match="ffmpeg failed"):
        path = rd.render_video(traj, tmp_path / "fallback.mp4", stop=10, width_px=160)
    assert path.endswith("fallback.gif")
    assert iio.imread(path, index=None).shape[0] == 10
    assert not (tmp_path / "fallback.mp4").exists()


def test_gsd_export_round_trips(traj, tmp_path):
    gsd_hoomd = pytest.importorskip("gsd.hoomd")
    path = rd.export_gsd(traj, tmp_path / "run.gsd")
    c = traj.config
    with gsd_hoomd.open(path, mode="r") as handle:
        assert len(handle) == traj.n_frames
        for k in (0, traj.n_frames - 1):
            frame = handle[k]
            assert frame.configuration.dimensions == 2
            # The box is padded in the vertical (issue 13), not [L_x, L_z]: see the tests below.
            np.testing.assert_allclose(frame.configuration.box,
                                       [c.width, box_height(c), 0, 0, 0, 0], rtol=1e-6)
            assert frame.particles.N == c.n_particles and frame.particles.types == ["A"]
            zc = frame.log["taichi_grains/container_z"][0]
            assert zc == pytest.approx(traj.container_z[k], rel=1e-12, abs=1e-15)
            pos = frame.particles.position.astype(np.float64)
            # float32 storage: 1e-7 relative of ~0.1 m
            np.testing.assert_allclose(pos[:, 0] + c.width / 2, traj.position[k, :, 0],
                                       atol=2e-8)
            np.testing.assert_allclose(pos[:, 1] + c.height / 2 + zc, traj.position[k, :, 1],
                                       atol=2e-8)
            np.testing.assert_allclose(pos[:, 2], 0.0)
            np.testing.assert_allclose(frame.particles.velocity[:, :2], traj.velocity[k],
                                       rtol=1e-6, atol=1e-9)
            np.testing.assert_allclose(frame.particles.diameter, c.diameter, rtol=1e-6)
        blob = handle[0].log["taichi_grains/config_json"].tobytes().decode()
        assert tg.SimulationConfig.from_dict(json.loads(blob)["configs"][0]["config"]) == c
    assert (tmp_path / "run.json").exists()


def test_gsd_missing_gives_an_install_hint(traj, tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "gsd", None)
    monkeypatch.setitem(sys.modules, "gsd.hoomd", None)
    with pytest.raises(ImportError, match=r"pip install taichi_grains\[gsd\]"):
        rd.export_gsd(traj, tmp_path / "x.gsd")


# ----------------------------------------------------------------------------- issue 13
def _strict_loads(text):
    """json.loads that refuses the non-standard NaN / Infinity tokens."""
    def refuse(token):
        raise ValueError(f"non-strict JSON token {token}")

    return json.loads(text, parse_constant=refuse)


def test_sidecars_and_png_metadata_are_strict_json(traj, tmp_path):
    fig = rd.new_figure(figsize=(2.0, 2.0), dpi=50)
    extra = {"nan": math.nan, "inf": [1.0, -math.inf], "np": np.float64("nan"),
             "count": np.int64(3), "array": np.array([0.5, np.nan])}
    run = tg.Trajectory(traj.time, traj.position, traj.velocity, traj.container_z, traj.config,
                        {"rest_velocity": math.nan, "counters": np.array([1, 2])})
    path = rd.save_figure(fig, tmp_path / "nan.png", run, extra=extra)
    side = _strict_loads((tmp_path / "nan.json").read_text())
    assert side["figure"] == {"nan": None, "inf": [1.0, None], "np": None, "count": 3,
                              "array": [0.5, None]}
    assert side["configs"][0]["run"] == {"rest_velocity": None, "counters": [1, 2]}
    assert side == rd.read_png_metadata(path)
    from PIL import Image

    with Image.open(path) as image:
        _strict_loads(image.text[PNG_KEY])
    assert _strict_loads(provenance_json({"x": math.inf})) == {"x": None}
    written = write_sidecar(tmp_path / "other.gsd", {"x": [math.nan]})
    assert _strict_loads(open(written).read()) == {"x": [None]}


def _two_walls_traj():
    """Three particles: A on the bottom, B under the lid above A, C touching A's side."""
    config = tg.SimulationConfig(n_particles=3, duration=0.01, gamma=20.0)
    d, r = config.diameter, config.radius
    t = np.arange(config.n_frames) * config.frame_interval
    zc = config.amplitude * np.sin(config.angular_frequency * t)
    position = np.empty((t.shape[0], 3, 2))
    position[:, :, 0] = [0.5 * config.width, 0.5 * config.width, 0.5 * config.width + 1.02 * d]
    position[:, 0, 1] = zc + r
    position[:, 1, 1] = zc + config.height - r
    position[:, 2, 1] = zc + r
    return tg.Trajectory(t, position, np.zeros_like(position), zc, config)


@pytest.mark.parametrize("frame", ["container", "lab"])
def test_gsd_box_is_padded_so_nothing_wraps_through_the_lid(frame, tmp_path):
    gsd_hoomd = pytest.importorskip("gsd.hoomd")
    run = _two_walls_traj()
    c = run.config
    path = rd.export_gsd(run, tmp_path / f"{frame}.gsd", frame=frame)
    with gsd_hoomd.open(path, mode="r") as handle:
        assert len(handle) == run.n_frames
        for k in range(run.n_frames):
            snap = handle[k]
            lx, ly, lz = snap.configuration.box[:3]
            assert snap.configuration.dimensions == 2 and lz == 0  # HOOMD's 2D box
            assert lx == pytest.approx(c.width, rel=1e-6)
            assert ly >= c.height + 2 * c.amplitude + 2 * c.diameter
            pos = snap.particles.position.astype(np.float64)
            assert np.all(np.abs(pos[:, 0]) <= lx / 2) and np.all(pos[:, 2] == 0)
            # Every particle more than d inside the vertical box edges.
            assert np.all(np.abs(pos[:, 1]) < ly / 2 - c.diameter)
            # The periodic image of the lid particle is far from the bottom particle.
            gap = ly - (pos[1, 1] - pos[0, 1])
            assert gap > 2 * c.diameter
            offset = c.height / 2 + (run.container_z[k] if frame == "container" else 0.0)
            np.testing.assert_allclose(pos[:, 1] + offset, run.position[k, :, 1], atol=2e-8)
        blob = handle[0].log["taichi_grains/config_json"].tobytes().decode()
        assert _strict_loads(blob)["figure"]["frame"] == frame
    with pytest.raises(ValueError, match="frame"):
        rd.export_gsd(run, tmp_path / "x.gsd", frame="wall")


def test_freud_finds_no_neighbours_through_the_lid(tmp_path):
    gsd_hoomd = pytest.importorskip("gsd.hoomd")
    freud = pytest.importorskip("freud")
    run = _two_walls_traj()
    d = run.config.diameter
    path = rd.export_gsd(run, tmp_path / "walls.gsd")
    with gsd_hoomd.open(path, mode="r") as handle:
        for k in (0, run.n_frames // 3, run.n_frames - 1):
            snap = handle[k]
            box = freud.box.Box.from_box(snap.configuration.box,
                                         dimensions=snap.configuration.dimensions)
            assert box.is2D
            points = snap.particles.position
            query = freud.locality.AABBQuery(box, points)
            nlist = query.query(points, {"r_max": 1.05 * d, "exclude_ii": True}).toNeighborList()
            pairs = {tuple(sorted(p)) for p in nlist[:]}
            # A-C touch side by side (the query works); A-B (bottom-lid) is not a pair.
            assert pairs == {(0, 2)}


def test_stability_diagram_rings_the_points_with_persistent_kinks():
    """The stability diagram shows where kink wave fronts live: a ring around every point whose
    sweep row has kinks in >= half of the windows, none elsewhere or for old rows."""
    from taichi_grains.render.diagram import stability_diagram

    rows = [{"frequency": f, "gamma": g, "period": 3 if g == 30.0 else 1, "status": 0,
             "kink_fraction": 0.9 if (f, g) == (70.0, 30.0) else 0.0}
            for f in (50.0, 70.0) for g in (20.0, 30.0)]
    rows.append({"frequency": 90.0, "gamma": 30.0, "period": 3, "status": 0})  # no column
    fig = stability_diagram(rows)
    ringed = [c for c in fig.axes[0].collections
              if "kinks" in str(c.get_label())]
    assert len(ringed) == 1
    np.testing.assert_array_equal(ringed[0].get_offsets(), [[70.0, 30.0]])
    none = stability_diagram([dict(r, kink_fraction=0.2) for r in rows[:4]])
    assert not [c for c in none.axes[0].collections if "kinks" in str(c.get_label())]


# ----------------------------------------------------------------------------- adaptive figures
ADAPTIVE_FREQS = [30.0, 50.0, 70.0, 90.0]


def _adaptive_truth(frequency, gamma, seed):
    """Period 2 at 10-15 and a period-3 band rising with f (none at 30 Hz)."""
    if 10.0 <= gamma <= 15.0:
        return 2
    if frequency >= 50.0 and 15.0 + frequency / 10.0 <= gamma <= 25.0 + frequency / 10.0:
        return 3
    return 1


def _fake_runner(configs, **options):
    """sweep.run_batch's contract from _adaptive_truth (no simulation)."""
    records = []
    for c in configs:
        c = c if isinstance(c, tg.SimulationConfig) else tg.SimulationConfig.from_dict(c)
        row = {"status": 0, "message": "", "period": _adaptive_truth(c.frequency, c.gamma, c.seed)}
        records.append({"row": row, "series": {"zcm": np.zeros(2)}})
    return records


@pytest.fixture(scope="module")
def adaptive_result(tmp_path_factory):
    base = tg.SimulationConfig(n_particles=60, width=40 * 0.8e-3, duration=0.3)
    return tg.adaptive_sweep(base, tmp_path_factory.mktemp("adaptive") / "fig3", lo=5.0,
                             hi=40.0, resolution=2.5, transient=0.1, progress=False,
                             runner=_fake_runner, frequency=ADAPTIVE_FREQS)


def test_adaptive_stability_diagram_shows_the_runs_the_lattice_and_the_edges(adaptive_result,
                                                                              tmp_path):
    from taichi_grains.adaptive import band_edges

    from taichi_grains.render.diagram import adaptive_points, adaptive_stability_diagram

    points = adaptive_points(adaptive_result)
    assert len(points) < 4 * 15  # the refinement left lattice points out
    roles = {p["role"] for p in points}
    assert "coarse" in roles and len(roles) >= 2
    assert roles <= {"coarse", "refine", "hint", "end", "flicker"}
    # Whether the flicker seeds run depends on the refinement rules: mark one point by hand so
    # that every marker is drawn (and one as a staggered line's deferred upper end).
    points[-1] = dict(points[-1], role="flicker")
    points[-2] = dict(points[-2], role="end")
    edges = {p: band_edges(adaptive_result, "frequency", period=p) for p in (2, 3)}
    fig = adaptive_stability_diagram(points, adaptive_result.grid, edges=edges, title="synthetic")
    ax = fig.axes[0]
    by_label = {c.get_label(): c for c in ax.collections}
    assert len(by_label["lattice point, not run"].get_offsets()) == 4 * 15 - len(points)
    markers = sum(len(c.get_offsets()) for label, c in by_label.items()
                  if label.startswith("run: "))
    assert markers == len(points)  # one role marker per point run
    labels = ax.get_legend().get_texts()
    assert {"period-3 band edges $\\pm$ error", "period-2 band edges $\\pm$ error",
            "run: deferred upper range end (staggered)"} <= {t.get_text() for t in labels}
    assert len(by_label["run: deferred upper range end (staggered)"].get_offsets()) == 1
    path = rd.save_figure(fig, tmp_path / "fig3_adaptive.png")
    assert _rgb(path).shape == (750, 1350, 3)
    with pytest.raises(ValueError, match="role"):
        adaptive_stability_diagram([dict(points[0], role="guess")], adaptive_result.grid)


def test_adaptive_stability_diagram_rings_the_points_with_persistent_kinks(tmp_path):
    """As the full-grid diagram does: a point is ringed where its runs' mean kink fraction is
    >= 1/2; a point with the kink column NaN (failed analysis) or absent is not."""
    from taichi_grains.render.diagram import adaptive_points, adaptive_stability_diagram

    def runner(configs, **options):
        out = _fake_runner(configs, **options)
        for c, rec in zip(configs, out):
            c = c if isinstance(c, tg.SimulationConfig) else tg.SimulationConfig.from_dict(c)
            kinked = (c.frequency, c.gamma) == (70.0, 22.5)  # a coarse point
            rec["row"]["kink_fraction"] = 0.8 if kinked else (math.nan if c.gamma == 40.0
                                                                else 0.3)
        return out

    base = tg.SimulationConfig(n_particles=60, width=40 * 0.8e-3, duration=0.3)
    result = tg.adaptive_sweep(base, tmp_path / "k", lo=5.0, hi=40.0, resolution=2.5,
                               transient=0.1, progress=False, runner=runner,
                               frequency=[50.0, 70.0])
    points = adaptive_points(result)
    by_place = {(p["frequency"], p["gamma"]): p["kink_fraction"] for p in points}
    assert by_place[(70.0, 22.5)] == 0.8 and math.isnan(by_place[(70.0, 40.0)])
    fig = adaptive_stability_diagram(points, result.grid)
    ringed = [c for c in fig.axes[0].collections if "kinks" in str(c.get_label())]
    assert len(ringed) == 1
    np.testing.assert_array_equal(ringed[0].get_offsets(), [[70.0, 22.5]])


def test_adaptive_threshold_panels_draw_edges_errors_and_runs(adaptive_result, tmp_path):
    from taichi_grains.adaptive import band_edges

    from taichi_grains.render.diagram import adaptive_points, adaptive_threshold_panels

    edges = band_edges(adaptive_result, "frequency", period=3)
    points = adaptive_points(adaptive_result)
    entries = list(edges.values())
    series = {"label": "wet", "x": ADAPTIVE_FREQS,
              "runs": [[(p["gamma"], p["class"]) for p in points if p["frequency"] == f]
                       for f in edges],
              **{k: [e[k] for e in entries] for k in ("lower_error", "upper_error")},
              "lower": [e["lower_edge"] for e in entries],
              "upper": [e["upper_edge"] for e in entries]}
    assert math.isnan(series["lower"][0]) and np.isfinite(series["lower"][1:]).all()
    panels = [{"title": "(a)", "xlabel": "f [Hz]", "series": [series]},
              {"title": "(b)", "xlabel": "f [Hz]", "series": [dict(series, label="dry")]}]
    fig = adaptive_threshold_panels(panels, ylim=(5.0, 40.0))
    assert len(fig.legends) == 1 and all(ax.get_legend() is None for ax in fig.axes)
    legend = {t.get_text() for t in fig.legends[0].get_texts()}
    assert {"wet: lower edge", "dry: upper edge", "wet: no period 3"} <= legend
    path = rd.save_figure(fig, tmp_path / "fig4_adaptive.png")
    assert _rgb(path).shape == (1125, 1350, 3)
    bad = [{"title": "(a)", "xlabel": "f", "series": [dict(series, runs=[])]}]
    with pytest.raises(ValueError, match="one entry per x value"):
        adaptive_threshold_panels(bad)


def test_threshold_panels_colour_a_law_alike_in_every_panel():
    # Fig. 4: panel (a) has dry and wet, the others wet only; wet must not change colour.
    from matplotlib.colors import to_hex

    from taichi_grains.render.diagram import threshold_panels

    def series(label, lo):
        return {"label": label, "x": [1.0, 2.0], "lower": [lo, lo + 2.5],
                "upper": [lo + 2.5, lo + 5.0], "step": 2.5}

    fig = threshold_panels([
        {"title": "a", "xlabel": "f", "series": [series("dry", 10.0), series("wet", 20.0)]},
        {"title": "b", "xlabel": "N", "series": [series("wet", 20.0)]}])
    colours = []
    for ax in fig.axes[:2]:
        handles, labels = ax.get_legend_handles_labels()
        colours.append({lab: to_hex(h[0].get_color()) for h, lab in zip(handles, labels)
                        if lab.endswith("lower")})
    assert colours[0]["wet lower"] == colours[1]["wet lower"]
    assert colours[0]["dry lower"] != colours[0]["wet lower"]
    # ... and the same marker; one legend below the panels, none inside them to cover points.
    wet = [next(h for h, lab in zip(*ax.get_legend_handles_labels()) if lab == "wet lower")
           for ax in fig.axes[:2]]
    assert wet[0][0].get_marker() == wet[1][0].get_marker()
    assert all(ax.get_legend() is None for ax in fig.axes)
    assert len(fig.legends) == 1
    assert {t.get_text() for t in fig.legends[0].get_texts()} == {
        "dry lower", "dry upper", "wet lower", "wet upper"}


def test_gsd_export_of_spheres_has_the_3d_box_and_all_three_components(tmp_path):
    gsd_hoomd = pytest.importorskip("gsd.hoomd")
    c = tg.SimulationConfig(n_particles=3, duration=0.005, gamma=20.0, depth=1.5e-3,
                            width=20 * 0.8e-3)
    t = np.arange(c.n_frames) * c.frame_interval
    zc = c.amplitude * np.sin(c.angular_frequency * t)
    position = np.zeros((t.size, 3, 3))
    position[:, :, 0] = [1e-3, 5e-3, 9e-3]
    position[:, :, 1] = [0.4e-3, 0.75e-3, 1.1e-3]
    position[:, :, 2] = zc[:, None] + np.array([0.4e-3, 5e-3, 10.8e-3])
    velocity = np.broadcast_to(np.array([0.1, -0.2, 0.3]), position.shape).copy()
    run = tg.Trajectory(t, position, velocity, zc, c)
    path = rd.export_gsd(run, tmp_path / "spheres.gsd")
    with gsd_hoomd.open(path, mode="r") as handle:
        snap = handle[len(handle) - 1]
        assert snap.configuration.dimensions == 3
        lx, ly, lz = snap.configuration.box[:3]
        assert lx == pytest.approx(c.width, rel=1e-6)
        assert ly >= c.depth + 2 * c.diameter  # front and back walls: padded, nothing wraps
        assert lz == pytest.approx(box_height(c), rel=1e-6)
        pos = snap.particles.position.astype(np.float64)
        np.testing.assert_allclose(pos[:, 0] + c.width / 2, position[-1, :, 0], atol=2e-8)
        np.testing.assert_allclose(pos[:, 1] + c.depth / 2, position[-1, :, 1], atol=2e-8)
        np.testing.assert_allclose(pos[:, 2] + c.height / 2 + zc[-1], position[-1, :, 2],
                                   atol=2e-8)
        np.testing.assert_allclose(snap.particles.velocity, velocity[-1], rtol=1e-6)


def test_a_snapshot_of_spheres_is_their_side_view(tmp_path):
    """A trajectory of spheres (F, N, 3) is drawn from the side: its (x, z), like disks."""
    from taichi_grains.render._common import scene_of

    c = tg.SimulationConfig(n_particles=2, duration=0.002, depth=2e-3)
    t = np.arange(c.n_frames) * c.frame_interval
    position = np.zeros((t.size, 2, 3))
    position[:, :, 0] = [0.01, 0.02]
    position[:, :, 1] = [0.5e-3, 1.5e-3]
    position[:, :, 2] = [0.4e-3, 2e-3]
    run = tg.Trajectory(t, position, np.zeros_like(position), np.zeros(t.size), c)
    np.testing.assert_array_equal(scene_of(run).position, position[..., ::2])
    path = rd.render_snapshot(run, 0, tmp_path / "side.png")
    assert os.path.getsize(path) > 1000
