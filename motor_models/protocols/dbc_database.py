"""A cantools database from messages, with the nodes their senders and receivers name (so a
dumped DBC lists them in `BU_`)."""

from collections.abc import Iterable
from typing import Any

from cantools.database.can import Database, Message, Node


def database_of(messages: Iterable[Message]) -> Any:
    """The database of `messages`; its nodes in order of first mention."""
    messages = list(messages)
    names: dict[str, None] = {}
    for message in messages:
        names.update(dict.fromkeys(message.senders))
        for signal in message.signals:
            names.update(dict.fromkeys(signal.receivers))
    return Database(messages, nodes=[Node(name) for name in names])
