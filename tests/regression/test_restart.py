"""Checkpoint and restart: a run stopped and restarted twice writes the bits of a run that never stopped.

Each scene (the bar, mixed FE/SPH, with subcycling; the FE beam; the impact of an ogive on a
Mazars block, with contact, damage and crater, and yawed, spinning and with friction) runs three
ways into three folders:

* straight through (the reference);
* stopped by SIGINT sent at a random step (the handler's flag stops it between two steps and a
  checkpoint is written), restarted, killed by an error at a later random step (no checkpoint
  then: the tables and fields.h5 hold rows and frames past the newest periodic checkpoint, which
  the second restart must cut back), restarted again to the end.

probes.csv, energy.csv, extrema.csv, crater.csv and every frame array of fields.h5 must then be
byte for byte those of the reference, and summary.json equal but for wall times and the
``restarts`` list. The steps are drawn by a seeded generator, so a failure can be replayed.
"""

from __future__ import annotations

import filecmp
import json
import os
import random
import signal

import numpy as np
import pytest
from click.testing import CliRunner

from arlequin.app.runner import run_deck
from arlequin.cli import main
from arlequin.deck import load_deck, load_deck_text
from arlequin.results.fields import read_fields
from arlequin.stepping.solver import Stepper
from tests.conftest import DECKS
from tests.unit.impact_scene import ogive_into_block
from tests.unit.test_fe_damage_guard import deck as guard_deck

#: summary.json keys that may differ between a restarted run and a straight one (wall clock; the
#: process's peak memory, which depends on what the process ran before: the tests that an xdist
#: worker ran earlier)
WALL_KEYS = {"wall_time", "wall_time_phases", "loop_time", "steps_per_second", "restarts", "peak_rss_bytes"}
TABLES = ("probes.csv", "energy.csv", "bodies.csv", "extrema.csv", "crater.csv")

IMPACT = ogive_into_block(
    "{model: mazars, density: 2300, young: 30 GPa, poisson: 0.22, tensile_strength: 19.3 MPa,\n"
    "        At: 1.0, Bt: 1.0e4, Ac: 1.2, Bc: 445, delay: {a: 1.0, tau_c: 8 us}}",
    "  fields: {every: 3 us, variables: [displacement, velocity, damage, stress]}\n"
    '  probes: [{name: slab_vz, point: [0, 0, "16 mm"], quantity: velocity, component: z}]\n'
    "  extrema: [{probe: slab_vz, count: 1}]\n"
    '  crater: {target: slab, face: {plane: {z: "20 mm"}}, projectile: projectile, damage_threshold: 0.5}\n'
    "  checkpoint: {every: 4 us}",
)

IMPACT_UPDATED = IMPACT.replace(IMPACT[IMPACT.index("{model: mazars"):IMPACT.index("}}") + 2],
                                "{model: hjc, density: 2300, young: 30 GPa, poisson: 0.22, "
                                "compressive_strength: 115 MPa, tensile_strength: 19.3 MPa}").replace(
    "    spacing: 2 mm\n", "    spacing: 2 mm\n    reference_update: {every: 3}\n").replace(
    "  - {parts: [projectile, slab]}\n", "  - {parts: [projectile, slab]}\n  - {parts: [slab, slab]}\n")

#: the impact with a yawed, spinning projectile and friction: its attitude, angular momentum and
#: moment, and the friction's history, carried by the checkpoints
IMPACT_TURNING = IMPACT.replace("    axis: [0, 0, -1]\n", "    axis: [0.2, 0, -1]\n    angular_velocity: [0, 3000, 500]\n").replace(
    "  - {parts: [projectile, slab]}\n", "  - {parts: [projectile, slab], friction: 0.2}\n")

#: (deck, overrides): each scene made small and short, with checkpoints every few steps
SCENES = {
    # 2.5 mm elements, 0.5 mm particles: m = 4 fine steps per coarse one, 36 steps
    "bar_mixed_subcycled": ("bar_mixed.yaml", [
        "time.end=4e-6", "time.subcycling=true", "parts.bar_fe.mesh.box.cells=[10,2,2]",
        'parts.bar_sph.region.box.min=["22.5 mm",0,0]', 'couplings.0.overlap.box.min=["22.5 mm",0,0]',
        "parts.bar_sph.spacing=0.5 mm", "output.fields.every=0.5e-6", "output.checkpoint.every=0.6e-6"]),
    "beam_fe": ("beam_fe.yaml", [
        "time.end=8e-6", "parts.beam.mesh.box.cells=[24,3,3]", "output.fields.every=2e-6",
        "output.checkpoint.every=1.5e-6"]),
    "impact": (None, []),
    "impact_turning": ("turning", []),
    # HJC with the reference updated every 3 steps and the block's self-contact: a restart
    # rebuilds the checkpoint's reference (its bonds, images and corrections)
    "impact_reference_update": ("reference_update", []),
    # the fe_damage guard warns at about step 10 of 45: its warning survives the restarts
    "fe_damage_guard": ("guard", ["time.end=8 us", "output.checkpoint.every=0.5 us"]),
}


def _deck(scene, tmp_path):
    name, overrides = SCENES[scene]
    if name is None:
        return load_deck_text(IMPACT, tmp_path)
    if name == "reference_update":
        return load_deck_text(IMPACT_UPDATED, tmp_path)
    if name == "turning":
        assert "angular_velocity" in IMPACT_TURNING and "friction: 0.2" in IMPACT_TURNING
        return load_deck_text(IMPACT_TURNING, tmp_path)
    if name == "guard":
        return load_deck_text(guard_deck("warn", 0.3), tmp_path, overrides)
    return load_deck(DECKS / name, overrides)


class _Interrupt:
    """Patch Stepper.advance to act at one step: send SIGINT to this process, or raise."""

    def __init__(self, monkeypatch):
        self.monkeypatch = monkeypatch

    def at(self, step: int, how: str) -> None:
        original = Stepper.advance

        def advance(stepper, n):
            if n == step:
                if how == "crash":
                    raise RuntimeError(f"simulated crash at step {n}")
                os.kill(os.getpid(), signal.SIGINT)
            original(stepper, n)

        self.monkeypatch.setattr(Stepper, "advance", advance)

    def off(self) -> None:
        self.monkeypatch.undo()


def assert_same_results(ref, run):
    """The tables byte for byte, every field frame bit for bit, the summary but for wall times."""
    for name in TABLES:
        assert (ref / name).exists() == (run / name).exists(), name
        if (ref / name).exists():
            assert filecmp.cmp(ref / name, run / name, shallow=False), name
    if (ref / "fields.h5").exists():
        a, b = read_fields(ref), read_fields(run)
        assert a.times.tobytes() == b.times.tobytes()
        for block, series in a.blocks.items():
            for var, frames in series.variables.items():
                assert frames.tobytes() == b.blocks[block].variables[var].tobytes(), (block, var)
    sa, sb = (json.loads((d / "summary.json").read_text()) for d in (ref, run))
    assert sa["restarts"] == [] and len(sb["restarts"]) == 2
    assert {k: v for k, v in sa.items() if k not in WALL_KEYS} == {k: v for k, v in sb.items() if k not in WALL_KEYS}


@pytest.mark.parametrize("scene", list(SCENES))
def test_run_stopped_twice_and_restarted_writes_the_bits_of_a_straight_run(scene, tmp_path, monkeypatch):
    deck = _deck(scene, tmp_path)
    ref = run_deck(deck, tmp_path / "ref", quiet=True)
    assert ref["finished"] and ref["restarts"] == []
    if scene == "bar_mixed_subcycled":
        assert ref["subcycling"]["substeps"] == 4
    if scene == "fe_damage_guard":  # one warning, written before the restarts below
        assert len(ref["warnings"]) == 1 and "strained past the damage threshold" in ref["warnings"][0]
    n = ref["steps"]
    rng = random.Random(f"restart-{scene}")
    first = rng.randrange(1, n // 2)
    second = rng.randrange(first + 2, n - 1)
    out = tmp_path / "run"
    hook = _Interrupt(monkeypatch)

    hook.at(first, "sigint")
    s1 = run_deck(deck, out, quiet=True)
    assert (s1["finished"], s1["stopped"], s1["steps_taken"]) == (False, "SIGINT", first + 1)
    assert s1["checkpoint"] == f"checkpoint-{first + 1:09d}.npz" and (out / s1["checkpoint"]).exists()

    hook.off()
    hook.at(second, "crash")
    with pytest.raises(RuntimeError, match="simulated crash"):
        run_deck(deck, out, quiet=True, restart=True)

    hook.off()
    s3 = run_deck(deck, out, quiet=True, restart=True)
    assert s3["finished"] and s3["stopped"] is None
    assert [r["step"] for r in s3["restarts"]][0] == first + 1
    assert first + 1 <= s3["restarts"][1]["step"] <= second
    assert_same_results(tmp_path / "ref", out)


# ----------------------------------------------------------------------------- refusals
SMALL = ["--set", "time.end=2e-6", "--set", "output.fields=null", "--set", "output.checkpoint.every=1e-6"]


def _invoke(*args):
    return CliRunner().invoke(main, [str(a) for a in args], catch_exceptions=False)


@pytest.fixture(scope="module")
def checkpointed(tmp_path_factory):
    """A finished bar_fe run with a checkpoint in its folder."""
    out = tmp_path_factory.mktemp("ckpt") / "bar"
    res = _invoke("run", DECKS / "bar_fe.yaml", "-q", "-o", out, *SMALL)
    assert res.exit_code == 0, res.output
    assert list(out.glob("checkpoint-*.npz"))
    return out


def test_restart_with_another_override_set_is_refused_with_exit_2(checkpointed):
    res = _invoke("run", DECKS / "bar_fe.yaml", "-q", "-o", checkpointed, "--restart", *SMALL,
                  "--set", "time.safety=0.8")
    assert res.exit_code == 2, res.output
    assert "another run" in res.output and "overrides" in res.output and "Traceback" not in res.output


def test_restart_with_another_deck_is_refused_with_exit_2(checkpointed, tmp_path):
    other = tmp_path / "bar_fe.yaml"
    other.write_text((DECKS / "bar_fe.yaml").read_text() + "\n# another deck\n")
    res = _invoke("run", other, "-q", "-o", checkpointed, "--restart", *SMALL)
    assert res.exit_code == 2, res.output
    assert "deck_sha256" in res.output


def test_restart_with_another_version_is_refused_with_exit_2(checkpointed, monkeypatch):
    import arlequin.app.runner as runner

    monkeypatch.setattr(runner, "__version__", "0.0.0-other")
    res = _invoke("run", DECKS / "bar_fe.yaml", "-q", "-o", checkpointed, "--restart", *SMALL)
    assert res.exit_code == 2, res.output
    assert "version" in res.output


def test_restart_without_a_checkpoint_says_so_with_exit_2(tmp_path):
    res = _invoke("run", DECKS / "bar_fe.yaml", "-q", "-o", tmp_path / "empty", "--restart", *SMALL)
    assert res.exit_code == 2, res.output
    assert "holds no checkpoint" in res.output and "Traceback" not in res.output


def test_a_checkpoint_holds_every_state_array_of_the_model(checkpointed):
    """The file is plain npz (no pickle) with the zones' arrays, the stepper's and recorder's."""
    path = sorted(checkpointed.glob("checkpoint-*.npz"))[-1]
    with np.load(path, allow_pickle=False) as z:
        keys = set(z.files)
        meta = json.loads(str(z["meta"]))
    for k in ("u", "v", "a", "f_int", "f_ext", "mass", "minv", "free", "physics.state", "physics.F"):
        assert f"zone/bar/{k}" in keys
    assert {"stepper/balance.external_work", "stepper/speed", "recorder/times", "recorder/next", "step"} <= keys
    assert meta["format"] == "arlequin-checkpoint/1" and meta["overrides"] == SMALL[1::2]
    assert not list(checkpointed.glob(".tmp-checkpoint-*"))


def test_sph_zone_with_removed_bonds_restored_from_its_arrays_steps_on_bitwise():
    """After fracture the corrections depend on the live bonds: they travel in the checkpoint."""
    from types import SimpleNamespace

    from arlequin.materials import build_material
    from arlequin.sph.zone import SPHZone

    s = 1e-3
    grid = np.arange(5) * s
    X = np.stack(np.meshgrid(grid, grid, grid, indexing="ij"), axis=-1).reshape(-1, 3)
    n = X.shape[0]
    mat = build_material(SimpleNamespace(model="elastic", density=2300.0, young=30e9, poisson=0.2))

    def zone():
        return SPHZone.build(X, np.full(n, s**3), s, "cubic_spline", mat, np.ones(n))

    rng = np.random.default_rng(7)
    u = 1e-6 * rng.standard_normal((n, 3))
    v = rng.standard_normal((n, 3))
    a, b = zone(), zone()
    a.remove_bonds(rng.random(a.neighbours.nnz) < 0.2)
    f = np.zeros((n, 3))
    a.internal_forces(u, v, 1e-8, f)
    saved = {k: x.copy() for k, x in a.state_arrays().items()}
    assert {"L", "grad", "gsum", "grad_rev"} <= set(saved)
    b.load_state_arrays(saved)
    fa, fb = np.zeros((n, 3)), np.zeros((n, 3))
    a.internal_forces(2 * u, v, 1e-8, fa)
    b.internal_forces(2 * u, v, 1e-8, fb)
    assert fa.tobytes() == fb.tobytes() and a.strain_energy() == b.strain_energy()
    assert "grad" not in zone().state_arrays()  # intact bonds: the build's own corrections


def test_checkpoints_fall_on_the_first_step_at_or_after_each_multiple_of_every():
    from arlequin.stepping.checkpoint import NEVER, RunControl

    dt, every = 0.3, 1.0
    done = []
    control = RunControl(dt, 20, every, write=lambda step, s, o: done.append(step))
    for step in range(21):
        if step >= control.due:
            assert not control.act(step, None, None)
    assert done == [4, 7, 10, 14, 17, 20]  # 1.2, 2.1, 3.0, 4.2, 5.1, 6.0 s: no drift along the grid
    assert RunControl(dt, 20).due == NEVER  # no checkpoint, no stop: the loop never calls act
    control.request_stop("SIGTERM")
    assert control.due == 0 and control.act(5, None, None) and done[-1] == 5


def test_fields_reopened_at_a_frame_count_go_on_as_one_writer_over_several_segments(tmp_path):
    """Segments of 2, 4, 8 frames: reopened at frame 3, the later segment goes and the frames
    written after it are unmarked, then the same frames land in the same places."""
    from arlequin.results.fields import Block, FieldWriter

    X = np.random.default_rng(3).random((5, 3))
    blocks = [Block("p", "points", X, None, {"u": ("node", 3)})]
    frames = [(0.1 * (k + 1), {"p": {"u": np.full((5, 3), float(k))}}) for k in range(7)]

    def write(out, ks, **kw):
        w = FieldWriter(out, blocks, {"deck": "d"}, expected_frames=2, **kw)
        for k in ks:
            w.write_frame(*frames[k])
        w.close()

    write(tmp_path / "straight", range(7))
    write(tmp_path / "run", range(7))
    assert (tmp_path / "run" / "fields-002.h5").exists()
    write(tmp_path / "run", [], resume_frames=3)
    assert read_fields(tmp_path / "run").times.size == 3 and not (tmp_path / "run" / "fields-002.h5").exists()
    write(tmp_path / "run", range(3, 7), resume_frames=3)
    a, b = read_fields(tmp_path / "straight"), read_fields(tmp_path / "run")
    assert a.times.tobytes() == b.times.tobytes()
    assert a.blocks["p"].variables["u"].tobytes() == b.blocks["p"].variables["u"].tobytes()
    with pytest.raises(ValueError, match="lacks frames written before the checkpoint"):
        write(tmp_path / "run", [], resume_frames=9)
