"""The simulator: moves the world and calls each robot's navigator (`simulate`), records
bags (`mcap_log`), checks a run independently of the monitors (`audit`), draws it (`plot`)."""
