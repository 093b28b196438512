"""jaxgrasp."""
