"""The bounds on what a client sends about examples (text lengths, batch sizes, the depth and
size of free-form JSON), as the schemas' validators get them: in pydantic's validation context,
``Model.model_validate(data, context=ContentLimits.of(settings).context())``. The API's routes
(`app.api.bodies.BoundedJSONRoute`), the console's forms (`app.ui.rendering.parse_form`) and
imports pass it; a model built in the process without one (seeds, benches, the drafts augmentation
stores) is not held to them.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from pydantic import ValidationInfo

if TYPE_CHECKING:
    from app.config import Settings

_KEY = "limits"


@dataclass(frozen=True)
class ContentLimits:
    max_text_chars: int
    max_batch_examples: int
    max_metadata_depth: int
    max_metadata_bytes: int

    @classmethod
    def of(cls, settings: Settings) -> ContentLimits:
        return cls(max_text_chars=settings.limits.max_text_chars,
                   max_batch_examples=settings.limits.max_batch_examples,
                   max_metadata_depth=settings.limits.max_metadata_depth,
                   max_metadata_bytes=settings.limits.max_metadata_bytes)

    def context(self) -> dict[str, Any]:
        """The validation context that carries these limits."""
        return {_KEY: self}


def limits_of(info: ValidationInfo) -> ContentLimits | None:
    """The limits a validator was given in its context; None when it was validated without."""
    found = (info.context or {}).get(_KEY) if isinstance(info.context, dict) else None
    return found if isinstance(found, ContentLimits) else None
