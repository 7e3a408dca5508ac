"""Chess as a MET-Bench domain: games played with python-chess or read from PGN (`domain`),
the FEN bookkeeping (`board`), move policies (`policies`), PGN reading (`pgn`), action
images (`render`) and the trace (`trace`)."""
