"""An exception as one short line, for the error rows and messages of runs that go on past a fault."""


def first_line(err: BaseException, limit: int = 160) -> str:
    """`Type: message` of an exception, first line only, at most `limit` characters."""
    text = f"{type(err).__name__}: {str(err).strip().splitlines()[0] if str(err).strip() else ''}"
    return text if len(text) <= limit else text[: limit - 3] + "..."
