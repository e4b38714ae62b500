"""The socket API: JSON-RPC 2.0 framing, the server, the method table, params, socket paths."""
