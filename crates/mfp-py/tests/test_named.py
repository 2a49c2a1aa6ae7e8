"""Shipped models by name and their cards; predict's dt= check and pad= for short histories."""

import pathlib
import shutil

import numpy as np
import pytest

import mfp

from conftest import REPO, SMALL, make_histories

WEIGHTS = REPO / "weights"
ETH_UCY = REPO.parent / "shared" / "data" / "eth_ucy"


def test_list_models_names_the_shipped_files():
    names = mfp.list_models()
    assert names == sorted(set(names))
    on_disk = {p.stem for p in WEIGHTS.glob("*.safetensors")}
    assert on_disk <= set(names), (on_disk, names)
    assert {"default", "pedestrian", "eth_ucy_hotel"} <= set(names)


def test_every_shipped_file_is_compiled_in():
    # A wheel installed without this repository serves Model.from_name from these copies.
    files = sorted(WEIGHTS.glob("*.safetensors"))
    assert files, "no weights/*.safetensors"
    for f in files:
        assert mfp._mfp._embedded_model(f.stem) == f.read_bytes(), f.name
        assert mfp.Model.from_bytes(mfp._mfp._embedded_model(f.stem)).hash == mfp.Model.load(f).hash
    assert mfp._mfp._embedded_model("no_such_model") is None


def test_from_name_is_the_file_and_has_its_card():
    by_name = mfp.Model.from_name("eth_ucy_hotel")
    by_path = mfp.Model.load(WEIGHTS / "eth_ucy_hotel.safetensors")
    assert by_name.hash == by_path.hash
    card = by_name.card
    assert card == by_path.card
    assert card.startswith("### `eth_ucy_hotel.safetensors`")
    for part in ("- data:", "- protocol:", "licence", by_name.hash, "| hotel |"):
        assert part in card, part


def test_default_by_name_is_the_bundled_model():
    if not mfp.has_default_model():
        pytest.skip("this build bundles no default model")
    assert mfp.Model.from_name("default").hash == mfp.Model.default().hash
    assert "vehicles.safetensors" in mfp.Model.default().card


def test_random_weights_have_no_card():
    assert mfp.Model.random(SMALL, seed=0).card is None


@pytest.mark.parametrize("name", ["eth_ucy_hotle", "no-such-model"])
def test_unknown_names_list_the_known_ones(name):
    with pytest.raises(ValueError) as e:
        mfp.Model.from_name(name)
    assert name in str(e.value) and "eth_ucy_hotel" in str(e.value)


@pytest.mark.parametrize("name", ["", "a/b", "x.safetensors", "../weights/default"])
def test_paths_are_not_names(name):
    with pytest.raises(ValueError, match="not a model name"):
        mfp.Model.from_name(name)


def test_mfp_weights_is_searched_first_and_cards_follow_copies(tmp_path, monkeypatch):
    shutil.copy(WEIGHTS / "eth_ucy_zara1.safetensors", tmp_path / "my_model.safetensors")
    monkeypatch.setenv("MFP_WEIGHTS", str(tmp_path))
    m = mfp.Model.from_name("my_model")
    assert "my_model" in mfp.list_models()
    assert m.card.startswith("### `eth_ucy_zara1.safetensors`")


def test_dt_must_be_the_models():
    model = mfp.Model.random(SMALL, seed=1)
    h = make_histories(3, model.hist_steps)
    ref = model.predict(h)
    assert np.array_equal(model.predict(h, dt=model.dt).means, ref.means)
    assert np.array_equal(model.predict(h, dt=model.dt * (1 + 1e-9)).means, ref.means)
    with pytest.raises(ValueError) as e:
        model.predict(h, dt=0.1)
    msg = str(e.value)
    assert msg.startswith("dt:") and "0.1 s" in msg and f"{model.dt} s" in msg
    for bad in (0.0, -0.2, float("nan"), float("inf")):
        with pytest.raises(ValueError, match="dt"):
            model.predict(h, dt=bad)


def test_pad_repeats_the_oldest_position():
    model = mfp.Model.random(SMALL, seed=2)
    H = model.hist_steps
    full = make_histories(3, H)
    lengths = [1, 3, H]
    short = [full[i, H - n:] for i, n in enumerate(lengths)]
    # Independent reference: the padding written out by hand.
    manual = np.stack([np.concatenate([np.repeat(s[:1], H - len(s), axis=0), s]) for s in short])
    assert manual.shape == full.shape
    got = model.predict(short, pad=True)
    want = model.predict(manual)
    assert np.array_equal(got.means, want.means) and np.array_equal(got.covs, want.covs)
    # Full histories are unchanged by pad=True; lists of lists work too.
    assert np.array_equal(model.predict(full, pad=True).means, model.predict(full).means)
    assert np.array_equal(model.predict([s.tolist() for s in short], pad=True).means, want.means)


def test_pad_refuses_what_it_cannot_pad():
    model = mfp.Model.random(SMALL, seed=2)
    H = model.hist_steps
    with pytest.raises(ValueError, match=r"histories\[1\]: .*more than the model's hist_steps"):
        model.predict([np.zeros((2, 2)), np.zeros((H + 1, 2))], pad=True)
    with pytest.raises(ValueError, match=r"histories\[0\]: expected shape \[h, 2\]"):
        model.predict([np.zeros((0, 2))], pad=True)
    with pytest.raises(ValueError, match=r"histories\[0\]: expected shape"):
        model.predict([np.zeros((3, 3))], pad=True)
    with pytest.raises(ValueError, match="no agents"):
        model.predict([], pad=True)
    with pytest.raises(ValueError, match="histories"):
        model.predict(5, pad=True)


def test_help_says_when_headings_may_be_omitted():
    doc = mfp.Model.predict.__doc__
    assert "May be omitted" in doc and "direction of motion" in doc
    sig = mfp.Model.predict.__text_signature__
    assert "dt=None" in sig and "pad=False" in sig
    stubs = (pathlib.Path(mfp.__file__).parent / "__init__.pyi").read_text()
    assert "may be omitted" in stubs and "pad: bool = False" in stubs


def _hotel_windows(n_windows):
    """ETH/UCY HOTEL windows of 20 frames (0.4 s apart) with the pedestrians present throughout."""
    rows = np.loadtxt(ETH_UCY / "all_data" / "biwi_hotel.txt")
    frames = np.unique(rows[:, 0])
    step = np.min(np.diff(frames))
    out = []
    for start in frames[::5]:
        window = start + step * np.arange(20)
        per = {}
        for f, p, x, y in rows[np.isin(rows[:, 0], window)]:
            per.setdefault(p, {})[f] = (x, y)
        tracks = [np.array([t[f] for f in window]) for t in per.values() if len(t) == 20]
        if tracks:
            out.append(np.stack(tracks))
        if len(out) == n_windows:
            break
    return out


def test_the_hotel_model_on_real_hotel_data():
    if not (ETH_UCY / "all_data" / "biwi_hotel.txt").is_file():
        pytest.skip("needs the ETH/UCY data in ../shared/data/eth_ucy (README: Data)")
    model = mfp.Model.from_name("eth_ucy_hotel")
    ml, cv = [], []
    for w in _hotel_windows(40):
        hist, fut = w[:, :8], w[:, 8:]
        pred = model.predict(hist, dt=0.4)
        best = pred.mode_probs.argmax(axis=1)
        mean = pred.means[np.arange(len(w)), best]
        ml.append(np.linalg.norm(mean - fut, axis=-1).mean(axis=1))
        v = hist[:, -1] - hist[:, -2]
        cvp = hist[:, -1][:, None] + np.arange(1, 13)[None, :, None] * v[:, None]
        cv.append(np.linalg.norm(cvp - fut, axis=-1).mean(axis=1))
    ml, cv = np.concatenate(ml), np.concatenate(cv)
    # The card's held-out HOTEL figures: ML ADE 0.32 m, constant velocity 0.32 m.
    assert len(ml) > 50
    assert ml.mean() < 0.6 and ml.mean() < 1.2 * cv.mean(), (ml.mean(), cv.mean())
    with pytest.raises(ValueError, match="0.4 s"):
        model.predict(hist, dt=0.8)
