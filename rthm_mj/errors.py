"""User-facing errors. The CLI prints these as one line and exits non-zero, no traceback."""


class RthmError(Exception):
    """Bad input or an impossible configuration: the message names the field and its allowed range."""


class ConfigError(RthmError, ValueError):
    """A configuration field is out of range or of the wrong type."""
