"""Checking recorded traces: the trace readers (`traces`), the verdicts and report
(`run`), the columnar fast path (`columnar`), slicing first-order traces by value
(`slicing`), ROS bags (`bags`) and the compiled-monitor cache (`cache`)."""
