"""Datasets: the simulator, reading, pandas and Parquet."""

import numpy as np
import pandas as pd
import pytest

import proprio


@pytest.fixture(scope="module")
def sim():
    return proprio.simulate("cyl20,circle", episodes=3, steps=40, seed=5)


def test_simulate_gives_the_requested_episodes(sim):
    assert len(sim) == 6
    assert sim.classes == ["circle", "cyl20"]
    assert sorted(set(sim.labels)) == ["circle", "cyl20"]
    roles = [r for _, r in sim.channels]
    assert "angle" in roles and "torque" in roles and "action" in roles
    e = sim.episode(0)
    assert e.ndim == 2 and e.shape[1] == len(sim.channels) and e.shape[0] > 40
    assert np.isfinite(e).all()
    with pytest.raises(IndexError):
        sim.episode(6)


def test_same_seed_same_data_other_seed_other_data(sim):
    again = proprio.simulate("cyl20,circle", episodes=3, steps=40, seed=5)
    pd.testing.assert_frame_equal(sim.to_pandas(), again.to_pandas())
    other = proprio.simulate("cyl20,circle", episodes=3, steps=40, seed=6)
    a, b = sim.to_pandas(), other.to_pandas()
    assert a.shape[1] == b.shape[1]
    assert a.shape != b.shape or not a.equals(b)


def test_to_pandas_is_the_parquet_table(sim, tmp_path):
    df = sim.to_pandas()
    names = [n for n, _ in sim.channels]
    assert list(df.columns) == ["episode", "label", "step"] + sim.meta_keys + names
    assert len(df) == sum(sim.episode(i).shape[0] for i in range(len(sim)))
    first = df[df.episode == sim.ids[0]]
    np.testing.assert_array_equal(first[names].to_numpy(), sim.episode(0))
    np.testing.assert_array_equal(first.step.to_numpy(), np.arange(len(first)))
    path = tmp_path / "sim.parquet"
    sim.write_parquet(path)
    pd.testing.assert_frame_equal(df, pd.read_parquet(path))
    # ... and the Rust reader restores the same dataset from it.
    back = proprio.read(path)
    assert back.classes == sim.classes and back.channels == sim.channels
    pd.testing.assert_frame_equal(back.to_pandas(), df)


def test_read_a_csv_with_named_columns(tmp_path):
    path = tmp_path / "rec.csv"
    path.write_text(
        "ep,obj,plan,p1,l1,junk\n"
        "e1,mug,1,0.1,5,x\n"
        "e1,mug,1,0.2,6,x\n"
        "e2,cup,2,0.3,7,x\n"
    )
    ds = proprio.read(path, episode="ep", label="obj", angles="p1", torques=["l1"], groups="plan")
    assert ds.ids == ["e1", "e2"] and ds.labels == ["mug", "cup"]
    assert ds.classes == ["cup", "mug"]
    assert ds.channels == [("p1", "angle"), ("l1", "torque")]
    assert ds.meta("plan") == ["1", "2"]
    np.testing.assert_array_equal(ds.episode(0), [[0.1, 5.0], [0.2, 6.0]])
    df = ds.to_pandas()
    assert list(df.columns) == ["episode", "label", "step", "plan", "p1", "l1"]
    assert df.p1.tolist() == [0.1, 0.2, 0.3] and df.step.tolist() == [0, 1, 0]


def test_from_pandas_round_trip(sim):
    df = sim.to_pandas()
    back = proprio.Dataset.from_pandas(df)
    assert back.classes == sim.classes and back.channels == sim.channels
    assert back.ids == sim.ids and back.meta_keys == sim.meta_keys
    pd.testing.assert_frame_equal(back.to_pandas(), df)
    for i in range(len(sim)):
        np.testing.assert_array_equal(back.episode(i), sim.episode(i))


def test_from_pandas_of_any_frame():
    df = pd.DataFrame(
        dict(
            trial=["a", "a", "b", "b", "b"],
            obj=["mug", "mug", "cup", "cup", "cup"],
            t=[1, 0, 2, 0, 1],
            pos=[0.2, 0.1, 0.5, 0.3, 0.4],
            load=[2.0, 1.0, 5.0, 3.0, 4.0],
            plan=["1", "1", "2", "2", "2"],
        )
    )
    ds = proprio.Dataset.from_pandas(
        df, episode="trial", label="obj", order="t", angles=["pos"], torques="load", groups="plan"
    )
    assert ds.ids == ["a", "b"] and ds.labels == ["mug", "cup"] and ds.meta("plan") == ["1", "2"]
    np.testing.assert_array_equal(ds.episode(1), [[0.3, 3.0], [0.4, 4.0], [0.5, 5.0]])
    with pytest.raises(ValueError, match="say which columns are channels"):
        proprio.Dataset.from_pandas(df, episode="trial", label="obj")
    with pytest.raises(TypeError, match="unexpected columns: speed"):
        proprio.Dataset.from_pandas(df, speed="pos")
