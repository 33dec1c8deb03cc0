"""Errors the suite reports to a user as one clear line, never as a traceback."""


class WaisError(Exception):
    """A problem with the user's input (a file, a parameter, a recording) that we can name."""


class ConfigError(WaisError):
    """A parameter or scenario file that cannot be used; the message names the field."""
