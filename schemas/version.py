"""The wire contract's version (DESIGN §4).

Every payload carries it (the envelope's ``"v"``); a receiver rejects any other. Bump it for any
change a receiver of the old contract would misread: a field added, removed, renamed or re-united,
a bound tightened, a message renamed.
"""

SCHEMA_VERSION = 1
