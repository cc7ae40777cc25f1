"""Built-in solver and post-processor plugins, one module each, registered by entry point."""
