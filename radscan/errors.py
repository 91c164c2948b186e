"""Exceptions raised by radscan; each names the field or argument, the rule and the value seen."""


class RadscanError(Exception):
    """Base class of every error raised by radscan."""


class ScenarioError(RadscanError, ValueError):
    """A scenario file or dictionary breaks a rule; the message names the field."""


class ResumeError(RadscanError, ValueError):
    """A folder handed to ``--resume`` holds no mission that can be continued."""


class OutDirError(RadscanError, ValueError):
    """An output folder cannot take a new survey (it holds an earlier one: records are kept)."""


class MissionError(RadscanError, RuntimeError):
    """A mission was driven out of order (run twice, resumed while running, ...)."""


class RobotConfigError(RadscanError, ValueError):
    """A robot configuration file breaks a rule; the message names the file and the field."""
