"""`CheckedField`: a typed input checked by the same pydantic field REST validates with.

The input is a text box, so it shows exactly what the user typed (a number box clamps
-5 to its minimum, or ignores "abc", and then disagrees with the value used). Every
change is validated with the field's own type and constraints -- e.g.
`ReplayParams.model_fields["k_f"]`, which `POST /api/jobs` answers with 422 -- and a
message beside the field says what is wrong and what is allowed. `value()` returns the
validated value of what is shown, or raises ConfigError: an action never runs with a
value other than the one in the box.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from typing import Annotated, Any

import viser
from pydantic import BaseModel, TypeAdapter, ValidationError

from dexforce_core.errors import ConfigError

log = logging.getLogger(__name__)


def field_adapter(model: type[BaseModel], name: str) -> TypeAdapter:
    """A validator of one field of `model`: its type with its constraints and validators."""
    info = model.model_fields[name]
    return TypeAdapter(Annotated[info.annotation, info])  # type: ignore[arg-type]


def validation_message(exc: ValidationError) -> str:
    """pydantic's reasons, joined (e.g. "Input should be greater than or equal to 0")."""
    return "; ".join(e["msg"] for e in exc.errors())


def show_number(value: float | int) -> str:
    """How a number is written into a field: integers as such, floats without noise."""
    if isinstance(value, int) and not isinstance(value, bool):
        return str(value)
    return f"{float(value):.6g}"


def show_seconds(t: float) -> str:
    """A time in s as the page writes it: 2 decimals."""
    return f"{float(t):.2f}"


class CheckedField:
    """A text input, its validator and a message line below it (current GUI container).

    Args:
        label: the field's label, also named in error messages.
        initial: the value shown first (must be valid).
        adapter: validates the text (`field_adapter(Model, "field")` for a REST field).
        fmt: writes a value into the box (default `show_number`; `show_seconds` for times).
    """

    def __init__(
        self,
        server: viser.ViserServer,
        label: str,
        initial: Any,
        adapter: TypeAdapter,
        hint: str | None = None,
        fmt: Callable[[Any], str] = show_number,
    ) -> None:
        self.label, self._adapter, self._fmt = label, adapter, fmt
        self.input = server.gui.add_text(label, fmt(initial), hint=hint)
        self.error = server.gui.add_markdown("", visible=False)
        self._on_valid: list[Callable[[Any], None]] = []

        @self.input.on_update
        def _(event) -> None:
            if event.client_id is None:  # written by the studio
                return
            try:
                value = self.value()
            except ConfigError:
                return
            for callback in self._on_valid:
                callback(value)

    def value(self) -> Any:
        """The validated value of the text shown; ConfigError (also shown) when invalid."""
        text = str(self.input.value).strip()
        try:
            value = self._adapter.validate_python(text)
        except ValidationError as exc:
            message = f"{self.label}: {validation_message(exc)} (got {text!r})"
            self.error.content = f"⚠ {message}"
            self.error.visible = True
            raise ConfigError(message) from None
        self.error.visible = False
        return value

    def set(self, value: float | int) -> None:
        """Show `value` (a valid one) and clear the message."""
        self.input.value = self._fmt(value)  # type: ignore[misc]
        self.error.visible = False

    def on_valid(self, callback: Callable[[Any], None]) -> None:
        """Call `callback(value)` whenever a user's edit is valid."""
        self._on_valid.append(callback)
