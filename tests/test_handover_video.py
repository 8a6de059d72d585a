"""benchmarks.handover_video: a seeded episode of a controller, as a GIF."""

import json

import pytest

pytest.importorskip("robosuite")


def test_a_v2_handover_is_written_as_a_gif_with_its_outcome(tmp_path) -> None:
    from PIL import Image

    from benchmarks import handover_video

    out = tmp_path / "v2.gif"
    handover_video.main(["--env", "v2", "--controller", "feed-forward", "--seed", "1000", "--every", "20", "--out", str(out)])
    record = json.loads(out.with_suffix(".json").read_text())
    assert record["controller"] == "feed-forward" and record["seed"] == 1000 and record["env"] == "v2"
    with Image.open(out) as gif:
        assert gif.n_frames == record["frames"] >= 2 and gif.size == (320, 240)
        assert gif.info["duration"] == round(1000 * 20 * 0.05 / 2.0)  # 20 ticks of 50 ms, played twice as fast
    from robot_envs.episode import Outcome

    assert Outcome(record["episode"]["outcome"]) is not Outcome.RUNNING  # the episode ran to its end


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--condition", "sideways"], "unknown condition 'sideways'; accepted: right, left"),
        (["--behaviour", "waves"], "unknown behaviour 'waves'; accepted: on_cue"),
        (["--every", "0"], "--every must be >= 1"),
        (["--env", "v1", "--controller", "feed-forward"], "it runs on task v2, not 'v1'"),
        (["--controller", "nowhere"], "neither 'scripted'"),
    ],
)
def test_bad_input_is_refused_with_what_is_accepted(argv, message, capsys) -> None:
    from benchmarks import handover_video

    with pytest.raises(SystemExit):
        handover_video.main(argv)
    assert message in capsys.readouterr().err
