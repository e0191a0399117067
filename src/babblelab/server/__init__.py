"""The live experiment server (FastAPI): participant API, WebSocket, admin API, audio."""


def create_app(*args, **kwargs):  # imported lazily so that `babblelab --help` stays fast
    from babblelab.server.app import create_app as _create_app

    return _create_app(*args, **kwargs)


__all__ = ["create_app"]
