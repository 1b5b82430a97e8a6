"""Code generation: resolved IR -> a standalone Python monitor module."""
