"""Safe readers of the map formats a user names (a Nav2 map's YAML and image), on top of
:func:`vegplan._io.read_input` (a regular file, size capped: no FIFO, no device, no folder).

- :func:`read_yaml_input`: PyYAML's safe loader refusing aliases (``*name``), so that a "billion
  laughs" file cannot expand; floats read as YAML 1.2 (and ``map_server``'s yaml-cpp) read them:
  ``2e-1`` is 0.2, not a string; the parser's failures (malformed, nesting deeper than the
  recursion limit, integers with more digits than Python converts) one-line errors naming the
  file.
- :func:`open_image`: an image read with pillow, its width and height read from its header and
  refused above :data:`MAX_IMAGE_PIXELS` before any pixel is decoded.
"""

from __future__ import annotations

import os
from typing import Any

from .._io import MAX_INPUT_BYTES, read_input, short_error
from ..errors import InputFileError, VegplanError

__all__ = ["read_yaml_input", "open_image", "MAX_YAML_BYTES", "MAX_IMAGE_PIXELS"]

MAX_YAML_BYTES = 2**20
"""Largest YAML file read (a Nav2 map's YAML is a few lines): 1 MiB."""
MAX_IMAGE_PIXELS = 4096 * 4096
"""Most pixels an input image may have (4096 x 4096, 16.8 million: a Nav2 map of 200 m x 200 m at
5 cm), checked from the header before the pixels are decoded."""


_YAML_LOADER: Any = None


def _yaml_loader() -> Any:
    """PyYAML's safe loader without aliases, with YAML 1.2 floats (built once, on first use)."""
    global _YAML_LOADER
    if _YAML_LOADER is None:
        import re

        import yaml

        class NoAliasLoader(yaml.SafeLoader):
            def compose_node(self, parent: Any, index: Any) -> Any:
                if self.check_event(yaml.AliasEvent):
                    event = self.peek_event()
                    raise yaml.composer.ComposerError(
                        None, None, f"an alias (*{event.anchor}) is not accepted: write the value out",
                        event.start_mark)
                return super().compose_node(parent, index)

        # YAML 1.2 (and yaml-cpp, which map_server uses) read 2e-1 and 1E3 as floats; YAML 1.1 wants a dot
        NoAliasLoader.add_implicit_resolver(
            "tag:yaml.org,2002:float",
            re.compile(r"^[-+]?(?:[0-9][0-9_]*(?:\.[0-9_]*)?|\.[0-9][0-9_]*)[eE][-+]?[0-9]+$"),
            list("-+0123456789."))
        _YAML_LOADER = NoAliasLoader
    return _YAML_LOADER


def read_yaml_input(path: str | os.PathLike[str], what: str = "YAML file", *,
                    error: type[VegplanError] = InputFileError, max_bytes: int = MAX_YAML_BYTES) -> Any:
    """The decoded YAML of the file ``path``: :func:`read_input` (at most ``max_bytes``), then
    PyYAML's safe loader refusing aliases, floats as YAML 1.2 reads them.

    Raises
    ------
    VegplanError
        (``error``) naming the file: every refusal of :func:`read_input`, not UTF-8, not valid
        YAML (with the line), an alias, nesting deeper than the recursion limit, or an integer
        with more digits than Python converts.
    """
    import yaml

    raw = read_input(path, what, error=error, max_bytes=max_bytes)
    name = str(path)
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError:
        raise error(f"{name}: not a UTF-8 text file (a {what} is YAML)") from None
    try:
        return yaml.load(text, Loader=_yaml_loader())  # noqa: S506 - a safe loader
    except yaml.MarkedYAMLError as e:
        where = f" (line {e.problem_mark.line + 1})" if e.problem_mark is not None else ""
        raise error(f"{name}: not valid YAML{where}: {short_error(e.problem or e)}") from None
    except yaml.YAMLError as e:
        raise error(f"{name}: not valid YAML ({short_error(e)})") from None
    except RecursionError:
        raise error(f"{name}: YAML nested too deeply") from None
    except (ValueError, OverflowError) as e:  # an integer with more digits than Python converts
        raise error(f"{name}: not usable YAML ({short_error(e)})") from None


def open_image(path: str | os.PathLike[str], what: str = "image", *, error: type[VegplanError] = InputFileError,
               max_pixels: int = MAX_IMAGE_PIXELS, max_bytes: int = MAX_INPUT_BYTES) -> Any:
    """The image file ``path`` opened with pillow, its pixels not decoded yet (call ``load()``).

    The file is read through :func:`read_input`; its width and height come from its header and
    are refused above ``max_pixels`` before any pixel is decoded.

    Raises
    ------
    VegplanError
        (``error``) naming the file: every refusal of :func:`read_input`, a format pillow cannot
        identify or a malformed header (a PGM ``maxval`` of 0 or above 65535, ...), or too many
        pixels.
    """
    import io
    import warnings

    from PIL import Image

    raw = read_input(path, what, error=error, max_bytes=max_bytes)
    name = str(path)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", Image.DecompressionBombWarning)
        try:
            im = Image.open(io.BytesIO(raw))
        except Image.DecompressionBombError as e:
            raise error(f"{name}: {what} has more than {max_pixels:,} pixels ({short_error(e)})") from None
        except Exception as e:  # noqa: BLE001 - pillow raises what its format plugins raise
            raise error(f"{name}: cannot read {what} ({short_error(e) or type(e).__name__})") from None
    w, h = im.size
    if w <= 0 or h <= 0:
        raise error(f"{name}: {what} has no pixels ({w} x {h})")
    if w * h > max_pixels:
        raise error(f"{name}: {what} is {w} x {h} = {w * h:,} pixels, more than the {max_pixels:,} read at most")
    return im
