"""Mitsuba's log, in shakehead's words: no raw Mitsuba lines (dates, colour codes) on the terminal.

:func:`install` replaces Mitsuba's console appender with one that drops what
shakehead says itself (a sampler rounding the sample count: see
:mod:`.samples`) and passes any other warning or error on as one plain line,
``shakehead: Mitsuba: <message>``, on stderr.

Only in shakehead's own process (a command line: :func:`own_process`, called by
:func:`shakehead.cli.run`): a program that uses the Python API keeps Mitsuba's
logger as it set it up, appenders and level alike.
"""

from __future__ import annotations

import re
import sys

#: Mitsuba messages that shakehead reports in its own words, or that carry nothing for a user
_SAID_ELSEWHERE = (re.compile(r"Sample count should be"), re.compile(r"rounding to \d+"),
                   re.compile(r"Received interrupt signal"))  # the job's own line says what was kept
_PREFIX = re.compile(r"^\S+ \S+ (WARN|ERROR|INFO|DEBUG|TRACE)\s+\[[^\]]*\]\s*")
_ANSI = re.compile(r"\x1b\[[0-9;]*m")
_INSTALLED: dict[int, object] = {}  # logger id -> its appender, kept alive here
_OWN = {"process": False}  # set by own_process(): the log is shakehead's to route


def own_process() -> None:
    """The process is a shakehead command line: Mitsuba's log is routed through shakehead from now on."""
    _OWN["process"] = True


def plain(text: str) -> str:
    """A Mitsuba log line without its date, level, class and colour codes."""
    return _PREFIX.sub("", _ANSI.sub("", text)).strip()


def install(mi, stream=None) -> None:
    """Route Mitsuba's log for the active variant through shakehead (idempotent per logger), in
    shakehead's own process only."""
    if not _OWN["process"]:
        return
    logger = mi.logger() if hasattr(mi, "logger") else mi.Thread.thread().logger()
    if id(logger) in _INSTALLED:
        return

    class _Appender(mi.Appender):
        def append(self, level, text):
            if level < mi.LogLevel.Warn or any(p.search(text) for p in _SAID_ELSEWHERE):
                return
            print(f"shakehead: Mitsuba: {plain(text)}", file=stream or sys.stderr)

        def log_progress(self, progress, name, formatted, eta, ptr=None):
            pass

    appender = _Appender()
    logger.clear_appenders()
    logger.add_appender(appender)
    logger.set_log_level(mi.LogLevel.Warn)
    _INSTALLED[id(logger)] = appender
