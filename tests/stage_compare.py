"""Compare two USD stages by content: the same prims, types, schemas and relationships, and attribute values
equal up to a tolerance for numbers (exported text of floats differs in its last digits across machines, and
poses computed in float32 in their last bits)."""

import numpy as np


def _value(v):
    if hasattr(v, "GetReal") and hasattr(v, "GetImaginary"):  # Gf quaternions
        return np.array([v.GetReal(), *v.GetImaginary()], dtype=np.float64)
    try:
        return np.asarray(v, dtype=np.float64)
    except (TypeError, ValueError):
        return None


def assert_stages_match(a, b, atol: float = 1e-6, rtol: float = 1e-6):
    """Numbers agree to ``atol`` + ``rtol`` |value|: a micrometre for positions, which FK in float32 and the
    scripted grasps' coordinate descent reach on any machine."""
    prims_a = {p.GetPath(): p for p in a.Traverse()}
    prims_b = {p.GetPath(): p for p in b.Traverse()}
    assert sorted(map(str, prims_a)) == sorted(map(str, prims_b))
    for path, pa in prims_a.items():
        pb = prims_b[path]
        assert pa.GetTypeName() == pb.GetTypeName(), path
        assert sorted(pa.GetAppliedSchemas()) == sorted(pb.GetAppliedSchemas()), path
        for rel in pa.GetRelationships():
            assert rel.GetTargets() == pb.GetRelationship(rel.GetName()).GetTargets(), (path, rel.GetName())
        names_a = sorted(attr.GetName() for attr in pa.GetAttributes() if attr.HasAuthoredValue())
        names_b = sorted(attr.GetName() for attr in pb.GetAttributes() if attr.HasAuthoredValue())
        assert names_a == names_b, path
        for name in names_a:
            va, vb = pa.GetAttribute(name).Get(), pb.GetAttribute(name).Get()
            na, nb = _value(va), _value(vb)
            if na is not None and nb is not None and na.dtype.kind == "f":
                np.testing.assert_allclose(na, nb, atol=atol, rtol=rtol, err_msg=f"{path}.{name}")
            else:
                assert va == vb, (path, name, va, vb)
