"""Progress on stderr: plain lines now and then in a log, a redrawn line on a terminal."""
import io
import sys

import pytest

from granograph import _progress
from granograph._progress import BATCH_SECONDS, Progress, format_seconds


class Tty(io.StringIO):
    def isatty(self):
        return True


class Clock:
    def __init__(self):
        self.t = 1000.0

    def __call__(self):
        return self.t


@pytest.fixture
def clock(monkeypatch):
    c = Clock()
    monkeypatch.setattr(_progress.time, "monotonic", c)
    return c


def test_a_log_gets_a_few_plain_lines(monkeypatch):
    err = io.StringIO()
    monkeypatch.setattr(sys, "stderr", err)
    bar = Progress(1000, unit="packing", desc="jam")
    for _ in range(1000):
        bar.update()
    bar.close()
    text = err.getvalue()
    assert "\r" not in text and "\x1b" not in text and text.endswith("\n")
    # done in a moment: the first line and the last
    lines = text.splitlines()
    assert lines[0] == "jam: 0/1000 packings (0%)"
    assert len(lines) == 2 and lines[-1].startswith("jam: 1000/1000 packings (100%) in ") and "packings/s" in lines[-1]


def test_a_line_every_ten_percent(monkeypatch, clock):
    err = io.StringIO()
    monkeypatch.setattr(sys, "stderr", err)
    bar = Progress(1000, unit="packing", desc="jam")
    for _ in range(1000):
        clock.t += 0.125  # 125 s in all
        bar.update()
    bar.close()
    text = err.getvalue()
    assert "\r" not in text and "\x1b" not in text
    lines = text.splitlines()
    assert 3 <= len(lines) <= 12
    assert lines[0] == "jam: 0/1000 packings (0%)"
    assert lines[1] == "jam: 100/1000 packings (10%), 12 s elapsed, about 1.9 min left"
    assert lines[-2] == "jam: 900/1000 packings (90%), 1.9 min elapsed, about 12 s left"
    assert lines[-1] == "jam: 1000/1000 packings (100%) in 2.1 min, 8 packings/s"
    assert len(lines) == 11


def test_capsys_is_not_a_terminal(capsys):
    bar = Progress(3, unit="figure")
    bar.update()
    bar.note("news")
    bar.update(2)
    bar.close()
    bar.close()  # a second close writes nothing more
    err = capsys.readouterr().err
    assert "\r" not in err and "\x1b" not in err
    assert err.splitlines()[0] == "0/3 figures (0%)" and "news\n" in err
    assert err.count("3/3 figures (100%) in ") == 1


def test_a_line_every_thirty_seconds_with_what_is_left(monkeypatch, clock):
    err = io.StringIO()
    monkeypatch.setattr(sys, "stderr", err)
    bar = Progress(1000, 100, unit="packing")  # a resumed run: 100 done before
    assert err.getvalue() == "100/1000 packings (10%), 100 already done\n"
    clock.t += 10
    bar.update()  # not 10 % more, not 30 s: no line
    assert err.getvalue().count("\n") == 1
    clock.t += BATCH_SECONDS
    bar.update(9)
    last = err.getvalue().splitlines()[-1]
    # 10 made in 40 s, 890 left: 3560 s
    assert last == "110/1000 packings (11%), 40 s elapsed, about 59 min left"
    clock.t += 1
    bar.update()
    assert err.getvalue().count("\n") == 2
    bar.close()
    assert err.getvalue().splitlines()[-1] == "111/1000 packings (11%) in 41 s, 0.268 packings/s"


def test_disabled_writes_nothing(capsys):
    bar = Progress(5, enabled=False)
    bar.update()
    bar.note("x")
    bar.close()
    assert capsys.readouterr().err == ""


def test_a_terminal_keeps_the_redrawn_line(monkeypatch):
    tty = Tty()
    monkeypatch.setattr(sys, "stderr", tty)
    monkeypatch.setitem(sys.modules, "tqdm", None)  # the plain redrawn line, tqdm or not installed
    bar = Progress(4, unit="file")
    bar.update()
    bar.note("news")
    bar.update(3)
    bar.close()
    text = tty.getvalue()
    assert text.count("\r") >= 4 and "\r4/4 files, " in text and "\nnews\n" in text and text.endswith("\n")


def test_format_seconds():
    assert [format_seconds(s) for s in (0.4, 89, 90, 1140, 1500, 5400)] == ["0 s", "89 s", "1.5 min", "19.0 min",
                                                                           "25 min", "1.5 h"]
