"""Robot bodies: the browser body (web/) and physical Reachy bodies play the same gesture files."""
