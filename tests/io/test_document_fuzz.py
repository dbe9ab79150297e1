"""Fuzz the document loader: mutated and random inputs only ever raise DocumentError."""

import json
import warnings

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from napari_curved_sections.io import Document, DocumentError, document_for_phantom

VALID = json.loads(document_for_phantom().to_json())
VALID_TEXT = json.dumps(VALID)

FUZZ = settings(
    max_examples=1200, deadline=None, suppress_health_check=list(HealthCheck), database=None
)

# values a hostile or broken writer could put anywhere
nasty = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(-(10**30), 10**30),
    st.floats(allow_nan=False, allow_infinity=False),
    st.sampled_from([1e308, -1e308, 5e-324, -0.0, 0.0, -1.0, 1e10, 2**63, -(2**63) - 1]),
    st.text(max_size=20),
    st.sampled_from(["", "aorta", "coons_1", "ruled", "coons", "parallel", "#fff", "mm"]),
    st.lists(st.floats(-10, 10), max_size=4),
    st.lists(st.lists(st.floats(-1e3, 1e3), min_size=3, max_size=3), max_size=4),
    st.dictionaries(st.text(max_size=5), st.integers(), max_size=3),
)


def _paths(node, prefix=()):
    yield prefix
    if isinstance(node, dict):
        for k, v in node.items():
            yield from _paths(v, (*prefix, k))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            yield from _paths(v, (*prefix, i))


PATHS = [p for p in _paths(VALID) if p]


def _mutate(data, path, op, value, key):
    parent = data
    for k in path[:-1]:
        parent = parent[k]
    last = path[-1]
    if op == "delete":
        del parent[last]
    elif op == "replace":
        parent[last] = value
    elif op == "rename" and isinstance(parent, dict):
        parent[key] = parent.pop(last)
    elif op == "wrap":
        parent[last] = [parent[last]]
    elif op == "unwrap" and isinstance(parent[last], list) and parent[last]:
        parent[last] = parent[last][0]
    elif op == "duplicate" and isinstance(parent, list):
        parent.append(parent[last])
    elif op == "insert" and isinstance(parent[last], dict):
        parent[last][key] = value
    return data


def _load(text):
    try:
        doc = Document.from_json(text)
    except DocumentError:
        return None
    # whatever validates must also build or fail with the same error type
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            doc.build_surfaces()
        except DocumentError:
            pass
    return doc


@FUZZ
@given(
    edits=st.lists(
        st.tuples(
            st.sampled_from(PATHS),
            st.sampled_from(
                ["delete", "replace", "rename", "wrap", "unwrap", "duplicate", "insert"]
            ),
            nasty,
            st.text(max_size=8),
        ),
        min_size=1,
        max_size=4,
    )
)
def test_mutated_documents(edits):
    data = json.loads(VALID_TEXT)
    for path, op, value, key in edits:
        try:
            data = _mutate(data, path, op, value, key)
        except (KeyError, IndexError, TypeError):
            continue  # an earlier edit removed this path
    _load(json.dumps(data))


@settings(max_examples=600, deadline=None, database=None)
@given(
    cut=st.integers(0, len(VALID_TEXT)),
    token=st.sampled_from(
        ["NaN", "Infinity", "-Infinity", "1e999", "-1e999", "[", "{", '"', "\\", "9" * 400, ""]
    ),
)
def test_truncated_and_spliced_text(cut, token):
    _load(VALID_TEXT[:cut])
    _load(VALID_TEXT[:cut] + token + VALID_TEXT[cut:])
    _load(VALID_TEXT[:cut] + token)


@settings(max_examples=600, deadline=None, database=None)
@given(st.binary(max_size=200) | st.text(max_size=200))
def test_random_bytes_and_text(blob):
    _load(blob)


json_values = st.recursive(
    st.none() | st.booleans() | st.integers() | st.floats(allow_nan=False) | st.text(max_size=6),
    lambda children: (
        st.lists(children, max_size=4) | st.dictionaries(st.text(max_size=6), children, max_size=4)
    ),
    max_leaves=20,
)


@settings(max_examples=400, deadline=None, database=None)
@given(
    st.fixed_dictionaries(
        {"format": st.just("napari-curved-sections"), "version": st.just(1)},
        optional={
            "units": json_values,
            "curves": st.lists(json_values, max_size=3),
            "surfaces": st.lists(json_values, max_size=3),
        },
    )
)
def test_random_structures_with_the_right_header(data):
    _load(json.dumps(data))
