"""Plain-value helpers of the core: JSON-safe values and checked configuration fields."""
