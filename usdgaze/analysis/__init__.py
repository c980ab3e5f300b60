"""Analysis: recordings -> nodes -> states -> sequences -> element values; evaluation."""
