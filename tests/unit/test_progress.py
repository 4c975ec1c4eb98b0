"""ivr_pin.runs.progress: a tqdm bar on a terminal, a few plain lines off one."""

import io

import pytest

from ivr_pin.runs.progress import LINE_EVERY_S, Progress, is_terminal


class Terminal(io.StringIO):
    """A stream that says it is a terminal."""

    def isatty(self) -> bool:
        return True


class Clock:
    """A wall clock the test moves by hand, s."""

    def __init__(self) -> None:
        self.now = 0.0

    def __call__(self) -> float:
        return self.now


def test_a_terminal_is_told_apart_from_a_file_a_pipe_and_a_closed_stream() -> None:
    assert is_terminal(Terminal())
    assert not is_terminal(io.StringIO())
    closed = io.StringIO()
    closed.close()
    assert not is_terminal(closed)  # isatty() raises ValueError on a closed stream
    assert not is_terminal(object())  # type: ignore[arg-type]


def test_on_a_terminal_it_is_a_tqdm_bar() -> None:
    stream = Terminal()
    with Progress(30, "track", "frame", stream=stream) as bar:
        assert bar.on_terminal
        for done in range(1, 31):
            bar.update_to(done, note="qp-strict" if done > 15 else None)
    shown = stream.getvalue()
    assert "\r" in shown  # the bar redraws itself in place
    assert "track: 100%" in shown and "30/30" in shown and "frame/s" in shown
    assert "qp-strict" in shown  # the note, as tqdm's postfix


def test_off_a_terminal_one_line_a_run() -> None:
    stream, clock = io.StringIO(), Clock()
    with Progress(900, "track", "frame", stream=stream, clock=clock) as bar:
        assert not bar.on_terminal
        for done in range(1, 901):
            clock.now = done / 100  # 9 s in all: no line before the end
            bar.update_to(done)
    assert stream.getvalue() == "track: 900/900 frames in 9.0 s\n"


def test_off_a_terminal_a_line_every_ten_seconds_at_most() -> None:
    stream, clock = io.StringIO(), Clock()
    with Progress(800, "sweep", "episode", stream=stream, clock=clock) as bar:
        for done in range(1, 801):
            clock.now = done * 0.125  # 100 s in all
            bar.update_to(done, note=f"seed {done}")
    lines = stream.getvalue().splitlines()
    assert len(lines) == 100 / LINE_EVERY_S
    assert lines[0] == "sweep: 80/800 episodes, 10.0 s (seed 80)"
    assert lines[-1] == "sweep: 800/800 episodes in 100.0 s (seed 800)"
    assert "\r" not in stream.getvalue()


def test_off_a_terminal_a_run_cut_short_says_where_it_stopped() -> None:
    stream, clock = io.StringIO(), Clock()
    with (
        pytest.raises(RuntimeError),
        Progress(10, "soak", "frame", stream=stream, clock=clock) as bar,
    ):
        bar.update_to(3)
        clock.now = 1.5
        raise RuntimeError("stopped")
    assert stream.getvalue() == "soak: 3/10 frames, 1.5 s\n"
    silent = io.StringIO()
    Progress(10, "soak", "frame", stream=silent).close()  # nothing done: nothing to say
    assert silent.getvalue() == ""


def test_one_unit_in_all_is_singular() -> None:
    stream = io.StringIO()
    with Progress(1, "sweep", "episode", stream=stream, clock=Clock()) as bar:
        bar.update_to(1)
        bar.update_to(1)  # done twice: said once
    assert stream.getvalue() == "sweep: 1/1 episode in 0.0 s\n"
