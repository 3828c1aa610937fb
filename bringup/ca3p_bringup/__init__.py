"""Starts the CA3P node set, records runs to MCAP and replays them."""
