"""The simulator's replay of recordings and its pictures, against the CLI's."""

import subprocess
from pathlib import Path

import pandas as pd
import pytest

import proprio
from test_recognizer import CLI, needs_cli

OPENHAND = Path(__file__).resolve().parents[3].parent / "shared/data/openhand/train.csv.gz"
needs_openhand = pytest.mark.skipif(
    not OPENHAND.exists(), reason=f"no shared OpenHand data at {OPENHAND}"
)

REPLAY_FLAGS = [
    "--episode-col", "episode", "--label-col", "object", "--group-col", "plan",
    "--angle-cols", "actuator_pos_1,actuator_pos_2",
    "--torque-cols", "actuator_load_1,actuator_load_2",
    "--action-cols", "action_1,action_2",
    "--target-cols", "target_pos_1,target_pos_2",
    "--pose-cols", "object_x_m,object_y_m,object_yaw_rad",
    "--tip-cols", "tip_force_1,tip_force_2", "--time-col", "time_s",
]  # fmt: skip


@pytest.fixture(scope="module")
def recording(tmp_path_factory):
    """Four recorded episodes of two objects (the OpenHand recordings' first rows)."""
    df = pd.read_csv(OPENHAND)
    firsts = df.groupby("object").episode.unique()
    keep = [e for eps in firsts.iloc[:2] for e in eps[:2]]
    path = tmp_path_factory.mktemp("rec") / "rec.csv"
    df[df.episode.isin(keep)].to_csv(path, index=False)
    return path


@needs_openhand
def test_replay_of_a_recording_file_with_the_openhand_columns(recording):
    sim = proprio.replay(recording, steps=30, seed=3)
    assert sim.summary["episodes"] + len(sim.summary["no_grasp"]) == 4
    assert len(sim) == sim.summary["episodes"] > 0
    names = [n for n, _ in sim.channels]
    assert names[:6] == [
        "actuator_pos_1", "actuator_pos_2", "actuator_load_1", "actuator_load_2",
        "action_1", "action_2",
    ]  # fmt: skip
    assert all(sim.episode(i).shape[0] <= 31 for i in range(len(sim)))
    assert set(sim.meta("source")) == {"proprio-sim replay"}
    again = proprio.replay(recording, steps=30, seed=3)
    pd.testing.assert_frame_equal(sim.to_pandas(), again.to_pandas())
    # A dataset read with the truth channels replays the same.
    ds = proprio.read(
        recording,
        episode="episode",
        label="object",
        groups="plan",
        angles="actuator_pos_1,actuator_pos_2",
        torques="actuator_load_1,actuator_load_2",
        actions="action_1,action_2",
        truth="target_pos_1,target_pos_2,time_s,object_x_m,object_y_m,object_yaw_rad,"
        "tip_force_1,tip_force_2",
    )
    pd.testing.assert_frame_equal(proprio.replay(ds, steps=30, seed=3).to_pandas(), sim.to_pandas())


@needs_openhand
@needs_cli
def test_replay_equals_the_cli_simulate_replay(recording, tmp_path):
    out = tmp_path / "cli.parquet"
    r = subprocess.run(
        [str(CLI), "simulate", "--replay", str(recording), "--steps", "30", "--seed", "3",
         "--out", str(out), *REPLAY_FLAGS],
        capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert r.returncode == 0, r.stderr
    ours = proprio.replay(recording, steps=30, seed=3).to_pandas()
    pd.testing.assert_frame_equal(ours, pd.read_parquet(out))


@needs_openhand
def test_replay_errors(recording):
    with pytest.raises(ValueError, match="angles: expected two columns"):
        proprio.replay(recording, angles="actuator_pos_1")
    with pytest.raises(TypeError, match="unexpected columns: speed"):
        proprio.replay(recording, speed="x")
    with pytest.raises(ValueError, match="unknown object|does not know"):
        proprio.replay(recording, objects="cyl20")
    sim = proprio.simulate("cyl20", episodes=1, steps=20)
    with pytest.raises(ValueError, match="replay: the recording has no channel `actuator_pos_1`"):
        proprio.replay(sim)
    with pytest.raises(OSError):
        proprio.replay(recording.parent / "missing.csv")


@pytest.fixture(scope="module")
def sim(tmp_path_factory):
    ds = proprio.simulate("cyl20,duck", episodes=1, steps=30, seed=4)
    path = tmp_path_factory.mktemp("sim") / "sim.parquet"
    ds.write_parquet(path)
    return ds, path


def test_render_gives_png_or_svg_bytes_or_writes_a_file(sim, tmp_path):
    ds, _ = sim
    png = proprio.render(ds, 0, frames=3)
    assert png.startswith(b"\x89PNG\r\n\x1a\n") and len(png) > 10_000
    by_id = proprio.render(ds, ds.ids[0], frames=3)
    assert by_id == png
    svg = proprio.render(ds, ds.ids[1], format="svg")
    assert b"<svg" in svg[:200]
    path = tmp_path / "ep.png"
    assert proprio.render(ds, 0, path, frames=3) is None
    assert path.read_bytes() == png


@needs_cli
def test_render_equals_the_cli_render(sim, tmp_path):
    ds, data = sim
    out = tmp_path / "cli.png"
    r = subprocess.run(
        [str(CLI), "render", "--data", str(data), "--episode", ds.ids[1], "--out", str(out),
         "--frames", "4"],
        capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert r.returncode == 0, r.stderr
    assert proprio.render(proprio.read(data), ds.ids[1], frames=4) == out.read_bytes()


def test_render_errors(sim, tmp_path):
    ds, _ = sim
    with pytest.raises(ValueError, match="no episode `nope` \\(2 episodes, e.g. `cyl20/00000`\\)"):
        proprio.render(ds, "nope")
    with pytest.raises(ValueError, match="frames must be at least 1"):
        proprio.render(ds, 0, frames=0)
    with pytest.raises(ValueError, match="unsupported picture format `jpg`"):
        proprio.render(ds, 0, tmp_path / "x.jpg")
    with pytest.raises(OSError):
        proprio.render(ds, 0, tmp_path / "no" / "dir" / "x.png")
    csv = tmp_path / "plain.csv"
    csv.write_text("ep,obj,a\ne1,cyl20,0.1\ne1,cyl20,0.2\n")
    plain = proprio.read(csv, episode="ep", label="obj", angles="a")
    with pytest.raises(ValueError, match="only simulated datasets"):
        proprio.render(plain, 0)
