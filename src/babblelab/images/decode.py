class ImageError(ValueError): pass
def decode_image(*a, **k): raise NotImplementedError
