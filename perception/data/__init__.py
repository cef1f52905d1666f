"""Reference data for touchstack.perception (published figures the perception code reports against)."""
