"""The mission language: parse, check, compile `.mission` files."""
