"""The wire contract's version (DESIGN §4).

Every payload carries it (the envelope's ``"v"``); a receiver rejects any other. Bump it for any
change a receiver of the old contract would misread: a field added, removed, renamed or re-united,
a bound tightened, a message renamed.
"""

SCHEMA_VERSION = 3
"""3: `BoundaryEstimate` names its ``index`` and may have no samples ("none yet").
2: `CrossingEvent` carries the position at the crossing's time, its ``sigma_m`` and the
decision's ``margin``; `BoundaryEstimate` is new."""
