"""CCSDS Orbit Mean-elements Messages (OMM 2.0) for SGP4 element sets, in KVN and XML.

An OMM holds what a TLE holds (mean elements in TEME, SGP4 theory, B*, the mean-motion derivatives,
the catalogue number), without the TLE's five-column limit on the catalogue number: a number above
339,999 (past Alpha-5) is written and read here, and :class:`models.tle.TLE` keeps it.

* :func:`write_omm_kvn`, :func:`write_omm_xml`: one element set, written atomically;
* :func:`read_omm`: a KVN or XML OMM (one or more segments) as ``TLE`` objects; a missing or
  malformed keyword is an error naming the file, the line (KVN) and the keyword.

Units as the standard gives them: mean motion in rev/day, angles in degrees, B* in 1/earth radii,
MEAN_MOTION_DOT and MEAN_MOTION_DDOT the TLE's ndot/2 [rev/day^2] and nddot/6 [rev/day^3].
"""
from __future__ import annotations

import math
import xml.etree.ElementTree as ET

from .files import atomic_write_text, creation_date
from .time import Epoch
from .tle import TLE, TLEError

__all__ = ["OMMError", "write_omm_kvn", "write_omm_xml", "read_omm", "omm_fields", "read_element_sets"]

MAX_CATALOGUE = 999_999_999      # NORAD_CAT_ID: up to nine digits


class OMMError(ValueError):
    """A malformed OMM; the message names the file, the line (KVN) and the keyword."""


def _object_id(tle: TLE) -> str:
    """The international designator as OBJECT_ID (YYYY-NNNP...), or 'UNKNOWN' when the element set has none."""
    d = tle.intl_designator.strip()
    if len(d) >= 6 and d[:5].isdigit():
        yy = int(d[:2])
        return f"{1900 + yy if yy >= 57 else 2000 + yy}-{d[2:5]}{d[5:]}"
    return "UNKNOWN"


def omm_fields(tle: TLE) -> tuple[list[tuple[str, str]], list[tuple[str, str]], list[tuple[str, str]]]:
    """(metadata, mean elements, TLE parameters) as (keyword, text) pairs, in the standard's order."""
    if not 0 <= tle.satnum <= MAX_CATALOGUE:
        raise OMMError(f"catalogue number {tle.satnum} outside 0..{MAX_CATALOGUE}")
    meta = [("OBJECT_NAME", tle.name or f"{tle.satnum}"), ("OBJECT_ID", _object_id(tle)), ("CENTER_NAME", "EARTH"),
            ("REF_FRAME", "TEME"), ("TIME_SYSTEM", "UTC"), ("MEAN_ELEMENT_THEORY", "SGP4")]
    mean = [("EPOCH", tle.epoch.iso("UTC", 6)), ("MEAN_MOTION", f"{tle.mean_motion:.8f}"),
            ("ECCENTRICITY", f"{tle.eccentricity:.7f}"), ("INCLINATION", f"{tle.inclination_deg:.4f}"),
            ("RA_OF_ASC_NODE", f"{tle.raan_deg % 360.0:.4f}"), ("ARG_OF_PERICENTER", f"{tle.argp_deg % 360.0:.4f}"),
            ("MEAN_ANOMALY", f"{tle.mean_anomaly_deg % 360.0:.4f}")]
    params = [("EPHEMERIS_TYPE", f"{tle.ephemeris_type:d}"), ("CLASSIFICATION_TYPE", tle.classification or "U"),
              ("NORAD_CAT_ID", f"{tle.satnum:d}"), ("ELEMENT_SET_NO", f"{tle.element_number:d}"),
              ("REV_AT_EPOCH", f"{tle.rev_number:d}"), ("BSTAR", f"{tle.bstar:.8e}"),
              ("MEAN_MOTION_DOT", f"{tle.ndot:.8e}"), ("MEAN_MOTION_DDOT", f"{tle.nddot:.8e}")]
    return meta, mean, params


_UNITS = {"MEAN_MOTION": "rev/day", "INCLINATION": "deg", "RA_OF_ASC_NODE": "deg", "ARG_OF_PERICENTER": "deg",
          "MEAN_ANOMALY": "deg", "BSTAR": "1/ER", "MEAN_MOTION_DOT": "rev/day**2", "MEAN_MOTION_DDOT": "rev/day**3"}


def write_omm_kvn(path, tle: TLE, originator: str = "odkit", comments=()):
    """One element set as a KVN OMM 2.0; ``comments`` go at the start of the metadata."""
    meta, mean, params = omm_fields(tle)
    out = ["CCSDS_OMM_VERS = 2.0", f"CREATION_DATE = {creation_date()}", f"ORIGINATOR = {originator}", ""]
    out += [f"COMMENT {c}" for c in comments]           # an OMM's metadata has no META_START/META_STOP
    out += [f"{k} = {v}" for k, v in meta] + [""]
    out += [f"{k} = {v}" + (f" [{_UNITS[k]}]" if k in _UNITS else "") for k, v in mean] + [""]
    out += [f"{k} = {v}" + (f" [{_UNITS[k]}]" if k in _UNITS else "") for k, v in params]
    atomic_write_text(path, "\n".join(out) + "\n")


def write_omm_xml(path, tle: TLE, originator: str = "odkit", comments=()):
    """One element set as an XML OMM 2.0 (the NDM/XML unqualified schema)."""
    meta, mean, params = omm_fields(tle)
    root = ET.Element("omm", {"xmlns:xsi": "http://www.w3.org/2001/XMLSchema-instance",
                              "xsi:noNamespaceSchemaLocation":
                                  "https://sanaregistry.org/r/ndmxml_unqualified/ndmxml-2.0.0-master-2.0.xsd",
                              "id": "CCSDS_OMM_VERS", "version": "2.0"})
    header = ET.SubElement(root, "header")
    ET.SubElement(header, "CREATION_DATE").text = creation_date()
    ET.SubElement(header, "ORIGINATOR").text = originator
    segment = ET.SubElement(ET.SubElement(root, "body"), "segment")
    md = ET.SubElement(segment, "metadata")
    for c in comments:
        ET.SubElement(md, "COMMENT").text = c
    for k, v in meta:
        ET.SubElement(md, k).text = v
    data = ET.SubElement(segment, "data")
    for group, rows in (("meanElements", mean), ("tleParameters", params)):
        el = ET.SubElement(data, group)
        for k, v in rows:
            ET.SubElement(el, k, {"units": _UNITS[k]} if k in _UNITS and k != "BSTAR" else {}).text = v
    ET.indent(root)
    atomic_write_text(path, '<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="unicode") + "\n")


_REQUIRED = ("EPOCH", "MEAN_MOTION", "ECCENTRICITY", "INCLINATION", "RA_OF_ASC_NODE", "ARG_OF_PERICENTER",
             "MEAN_ANOMALY", "NORAD_CAT_ID")


def _to_tle(path, fields: dict, where: dict) -> TLE:
    """A TLE from one segment's keyword -> text; ``where`` gives each keyword's line for the messages."""
    def at(k):
        return f"{path}:{where[k]}" if where.get(k) else f"{path}"
    for k in _REQUIRED:
        if k not in fields:
            raise OMMError(f"{path}: keyword {k} is missing")
    theory = fields.get("MEAN_ELEMENT_THEORY", "SGP4").upper()
    if theory not in ("SGP4", "SGP/SGP4"):
        raise OMMError(f"{at('MEAN_ELEMENT_THEORY')}: MEAN_ELEMENT_THEORY {theory!r}: only SGP4 elements are read")
    frame = fields.get("REF_FRAME", "TEME").upper()
    if frame != "TEME":
        raise OMMError(f"{at('REF_FRAME')}: REF_FRAME {frame!r}: SGP4 elements are in TEME")

    def num(k, default=None, kind=float):
        if k not in fields:
            return default
        try:
            x = kind(fields[k])
        except ValueError:
            raise OMMError(f"{at(k)}: {k} = {fields[k]!r} is not a number") from None
        if not math.isfinite(x):
            raise OMMError(f"{at(k)}: {k} = {fields[k]!r} is not finite")
        return x
    n = num("MEAN_MOTION")
    e = num("ECCENTRICITY")
    if not n > 0:
        raise OMMError(f"{at('MEAN_MOTION')}: MEAN_MOTION = {n} rev/day must be positive")
    if not 0.0 <= e < 1.0:
        raise OMMError(f"{at('ECCENTRICITY')}: ECCENTRICITY = {e} outside 0 <= e < 1")
    inc = num("INCLINATION")
    if not 0.0 <= inc <= 180.0:
        raise OMMError(f"{at('INCLINATION')}: INCLINATION = {inc} deg outside 0..180")
    satnum = num("NORAD_CAT_ID", kind=int)
    if not 0 <= satnum <= MAX_CATALOGUE:
        raise OMMError(f"{at('NORAD_CAT_ID')}: NORAD_CAT_ID = {satnum} outside 0..{MAX_CATALOGUE}")
    try:
        epoch = Epoch(fields["EPOCH"], "UTC")
    except (ValueError, TypeError) as exc:
        raise OMMError(f"{at('EPOCH')}: EPOCH = {fields['EPOCH']!r} is not a UTC time: {exc}") from None
    oid = fields.get("OBJECT_ID", "")
    desig = ""
    if len(oid) >= 8 and oid[:4].isdigit() and oid[4] == "-":
        desig = oid[2:4] + oid[5:]
    return TLE(satnum, epoch, inc, num("RA_OF_ASC_NODE") % 360.0, e, num("ARG_OF_PERICENTER") % 360.0,
               num("MEAN_ANOMALY") % 360.0, n, num("BSTAR", 0.0), num("MEAN_MOTION_DOT", 0.0),
               num("MEAN_MOTION_DDOT", 0.0), fields.get("CLASSIFICATION_TYPE", "U")[:1], desig,
               num("EPHEMERIS_TYPE", 0, int), num("ELEMENT_SET_NO", 999, int), num("REV_AT_EPOCH", 0, int),
               fields.get("OBJECT_NAME"))


def _read_kvn(path, text: str) -> list[TLE]:
    out, fields, where = [], {}, {}
    for lineno, line in enumerate(text.splitlines(), 1):
        s = line.strip()
        if not s or s.startswith("COMMENT") or s in ("META_STOP", "DATA_START", "DATA_STOP",
                                                      "COVARIANCE_START", "COVARIANCE_STOP"):
            continue
        if (s == "META_START" or s.startswith("OBJECT_NAME")) and "EPOCH" in fields:     # the next segment
            out.append(_to_tle(path, fields, where))
            fields, where = {}, {}
        if s == "META_START":
            continue
        if "=" not in s:
            raise OMMError(f"{path}:{lineno}: expected 'KEYWORD = value', got {s!r}")
        k, v = (x.strip() for x in s.split("=", 1))
        if v.endswith("]") and "[" in v:                     # a unit in brackets
            v = v[:v.rindex("[")].strip()
        if not k.replace("_", "").isalnum() or not k.isupper():
            raise OMMError(f"{path}:{lineno}: {k!r} is not a keyword")
        if k in fields and k not in ("CCSDS_OMM_VERS", "CREATION_DATE", "ORIGINATOR"):
            raise OMMError(f"{path}:{lineno}: keyword {k} given twice in one segment (line {where[k]} first)")
        fields[k], where[k] = v, lineno
    if "EPOCH" not in fields and not out:
        raise OMMError(f"{path}: no element set (keyword EPOCH not found)")
    if fields:
        out.append(_to_tle(path, fields, where))
    return out


def _read_xml(path, text: str) -> list[TLE]:
    try:
        root = ET.fromstring(text)
    except ET.ParseError as exc:
        raise OMMError(f"{path}:{exc.position[0]}: not well-formed XML: {exc}") from None
    segments = [el for el in root.iter() if el.tag.split("}")[-1] == "segment"]
    if not segments:
        raise OMMError(f"{path}: no <segment> element: not an OMM")
    out = []
    for seg in segments:
        fields = {}
        for el in seg.iter():
            tag = el.tag.split("}")[-1]
            if len(el) == 0 and el.text is not None and tag.isupper():
                fields[tag] = el.text.strip()
        out.append(_to_tle(path, fields, {}))
    return out


def read_omm(path) -> list[TLE]:
    """The element sets of a KVN or XML OMM (told apart by the first character), as TLEs."""
    try:
        text = open(path, encoding="utf-8").read()
    except UnicodeDecodeError as exc:
        raise OMMError(f"{path}: not a text file ({exc.reason} at byte {exc.start})") from None
    try:
        return _read_xml(path, text) if text.lstrip().startswith("<") else _read_kvn(path, text)
    except TLEError as exc:
        raise OMMError(f"{path}: {exc}") from None


def read_element_sets(path) -> list[TLE]:
    """Element sets from a TLE file (2- or 3-line) or an OMM (KVN or XML), told apart by the content."""
    from .tle import read_tle_file
    with open(path, "rb") as fh:
        head = fh.read(200).lstrip()
    if head.startswith(b"<") or head.startswith(b"CCSDS_OMM_VERS"):
        return read_omm(path)
    return read_tle_file(path)
