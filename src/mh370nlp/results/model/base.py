"""What every output model shares: strict sections, the document head (``schema_version``, ``kind``) and the
value types of the documents (a UTC time, a sha256).

A :class:`Section` declares every key it may hold: an unknown (misspelt) key, a missing required key, a string
where a number belongs, a fraction where a count belongs or a boolean where a number belongs is refused.  A
number may be written as a JSON integer where a float is declared (``25`` for ``25.0``); NaN and infinities are
refused (the writer turns them into null first, where the model allows null).  Where a section is a map whose
keys are data (parameter names, box names, statuses, stage names), it is typed ``dict[str, X]``: its keys are
free, its values are checked.

A :class:`Document` is the top of one JSON file.  Its ``kind`` field holds the kind as its only value; its
``schema_version`` field is a ``Literal`` of every version this package reads, and its default is the version it
writes.  That one line is the only place a document's version is written down: :attr:`Document.VERSION`,
:attr:`Document.READS` and :attr:`Document.KIND` are read from it.
"""

from __future__ import annotations

from typing import Annotated, Any, ClassVar, get_args

from pydantic import BaseModel, ConfigDict, Field

ISO_UTC_PATTERN = r"^\d{4}-\d{2}-\d{2}T\d{2}:\d{2}:\d{2}(\.\d+)?Z$"
SHA256_PATTERN = r"^[0-9a-f]{64}$"

UtcTime = Annotated[str, Field(pattern=ISO_UTC_PATTERN, description="ISO 8601 UTC")]
Sha256 = Annotated[str, Field(pattern=SHA256_PATTERN, description="sha256 of the file's content (hex)")]
NonNegative = Annotated[float, Field(ge=0)]
Count = Annotated[int, Field(ge=0)]


class Section(BaseModel):
    """A strict part of a document: every key declared, every value of its declared type."""

    model_config = ConfigDict(extra="forbid", strict=True, allow_inf_nan=False)


class Document(Section):
    """The top of a result document.  A subclass declares ``schema_version`` (a ``Literal`` of the versions it
    reads, defaulting to the one it writes) and ``kind`` (a ``Literal`` of one value, its default), a title, a
    description and the name of its schema file; nothing else is needed to write, read and ship it."""

    KIND: ClassVar[str]
    VERSION: ClassVar[str]
    READS: ClassVar[tuple[str, ...]]
    TITLE: ClassVar[str]
    SCHEMA_FILE: ClassVar[str]

    @classmethod
    def __pydantic_init_subclass__(cls, **kwargs: Any) -> None:
        super().__pydantic_init_subclass__(**kwargs)
        version, kind = cls.model_fields["schema_version"], cls.model_fields["kind"]
        cls.VERSION, cls.KIND = version.default, kind.default
        cls.READS = get_args(version.annotation)
        if cls.VERSION not in cls.READS or get_args(kind.annotation) != (cls.KIND,):
            raise TypeError(f"{cls.__name__}: schema_version and kind must be Literals whose default they hold")

    @classmethod
    def head(cls) -> dict[str, str]:
        """``schema_version`` (the one written) and ``kind``: the first two keys of a document of this model."""
        return {"schema_version": cls.VERSION, "kind": cls.KIND}

    @classmethod
    def version_fault(cls, version: Any) -> str | None:
        """Why a document of ``schema_version`` ``version`` cannot be read by this package (None if it can)."""
        if version in cls.READS:
            return None
        reads = ", ".join(cls.READS)
        if version is None:
            return f"no schema_version (a {cls.KIND} document has one; this mh370nlp reads {reads})"
        try:
            newer = _version_key(str(version)) > max(_version_key(v) for v in cls.READS)
        except ValueError:
            return f"schema_version {version!r} of {cls.KIND} is not a version (this mh370nlp reads {reads})"
        if newer:
            return (
                f"schema_version {version} of {cls.KIND} is newer than this mh370nlp reads ({reads}): written by a "
                "later release; upgrade mh370nlp to read it"
            )
        return (
            f"schema_version {version} of {cls.KIND} is older than this mh370nlp reads ({reads}): re-run the "
            "command that wrote it"
        )


def _version_key(version: str) -> tuple[int, ...]:
    return tuple(int(p) for p in version.split("."))
