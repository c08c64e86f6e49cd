"""The records shipped with the package: El Centro 1940 and the further PEER NGA-West2 stations."""

from __future__ import annotations

import dataclasses
import functools
import importlib.resources

from .motion import GroundMotion
from .readers import read_at2, read_csv

__all__ = ["elcentro"]


_ELCENTRO = {
    "chopra": dict(
        file="elcentro_chopra.csv",
        name="El Centro 1940 NS (Chopra/Penzien digitisation)",
        provenance=("Imperial Valley 1940-05-19, El Centro, N-S; Chopra's digitisation of the "
                    "Penzien version, dt 0.02 s, units g; from the structdyn package (MIT "
                    "licence, structdyn_LICENSE_MIT.txt)"),
    ),
    "peer": dict(
        file="RSN6_IMPVALL.I_I-ELC180-hor1.AT2",
        name="El Centro 1940 NS (PEER NGA-West2 RSN6 ELC180)",
        provenance=("PEER NGA-West2 database, RSN 6, Imperial Valley-02 1940-05-19, El Centro "
                    "Array #9, component 180; cite Ancheta T.D. et al. (2014), NGA-West2 "
                    "database, Earthquake Spectra 30(3), 989-1005"),
    ),
    "usgs": dict(
        file="elcentro_NS_usgs.dat",
        name="El Centro 1940 NS (USGS digitisation)",
        provenance=("Imperial Valley 1940-05-19, El Centro (Imperial Valley Irrigation District), "
                    "N-S; the USGS/Caltech digitisation as distributed with T. Irvine's "
                    "vibrationdata tools, dt 0.01 s, units g; from nkatsinas/vibrationdata_matlab, "
                    "elcentro_NS.dat @ 5b1ce3ca556c75e4669ea991639d43dc95696fc6; US public-domain "
                    "data"),
    ),
}


_PEER_CITATION = "cite Ancheta T.D. et al. (2014), NGA-West2 database, Earthquake Spectra 30(3), 989-1005"
_SIMCENTER = "via NHERI-SimCenter/EE-UQ (BSD-2-Clause repository), {path} @ {commit}"

_EEUQ_2 = "17d664caa6c24d4b6b19995a795aee2b84ebb0ac"


def _peer(file, title, rsn, event, path, commit=_EEUQ_2):
    return dict(file=file, name=f"{title} (PEER NGA-West2 RSN{rsn})",
                provenance=(f"PEER NGA-West2 RSN {rsn}, {event}; " + _SIMCENTER.format(path=path, commit=commit)
                            + "; " + _PEER_CITATION))


#: The further PEER NGA-West2 records shipped with the package, by name (:func:`record`);
#: provenance in ``data/ground_motions/README.md``. As recorded (not compressed, not scaled).
RECORDS = {
    "taft1952": _peer("taft1952_TaftLincolnSchool-021.AT2", "Kern County 1952, Taft Lincoln School, 21 deg", 15,
                      "Kern County 1952-07-21, Taft Lincoln School, component 021",
                      "Tests/eeuq-0003/templatedir/RSN15_KERN_TAF021.AT2", "3c5339f74b86998fc68af0df7cf1b4e2ce7b1cf7"),
    "lomaprieta1989": _peer("lomaprieta1989_PaloAltoSLAC-360.AT2", "Loma Prieta 1989, Palo Alto SLAC Lab, 360 deg",
                            787, "Loma Prieta 1989-10-18, Palo Alto - SLAC Lab, component 360",
                            "Examples/eeuq-0010/src/templatedir_SIM/RSN787_LOMAP_SLC360.AT2"),
    "chichi1999": _peer("chichi1999_TCU078-E.AT2", "Chi-Chi 1999, TCU078, E", 1512,
                        "Chi-Chi (Taiwan) 1999-09-20, TCU078, component E",
                        "Examples/eeuq-0010/src/templatedir_SIM/RSN1512_CHICHI_TCU078-E.AT2"),
    "northridge1994": _peer("northridge1994_SylmarConverterSta-142.AT2",
                            "Northridge 1994, Sylmar Converter Station, 142 deg", 1084,
                            "Northridge-01 1994-01-17, Sylmar - Converter Sta, component 142",
                            "Examples/eeuq-0010/src/templatedir_SIM/RSN1084_NORTHR_SCS142.AT2"),
    "sanfernando1971_pacoimadam": _peer(
        "sanfernando1971_PacoimaDam-164.AT2", "San Fernando 1971, Pacoima Dam (upper left abutment), 164 deg", 77,
        "San Fernando 1971-02-09, Pacoima Dam (upper left abut), component 164",
        "Tests/eeuq-0003/templatedir/RSN77_SFERN_PUL164.AT2"),
    "imperialvalley1979_elcentro6": _peer(
        "imperialvalley1979_ElCentroArray6-230.AT2", "Imperial Valley 1979, El Centro Array #6, 230 deg", 181,
        "Imperial Valley-06 1979-10-15, El Centro Array #6, component 230",
        "Examples/eeuq-0010/src/templatedir_SIM/RSN181_IMPVALL.H_H-E06230.AT2"),
    "imperialvalley1979_meloland": _peer(
        "imperialvalley1979_ElCentroMeloland-270.AT2",
        "Imperial Valley 1979, El Centro Meloland Geot. Array, 270 deg", 171,
        "Imperial Valley-06 1979-10-15, El Centro - Meloland Geot. Array, component 270",
        "Examples/eeuq-0010/src/templatedir_SIM/RSN171_IMPVALL.H_H-EMO270.AT2"),
    "landers1992_lucerne": _peer(
        "landers1992_Lucerne-260.AT2", "Landers 1992, Lucerne, 260 deg", 879,
        "Landers 1992-06-28, Lucerne, component 260",
        "Examples/eeuq-0010/src/templatedir_SIM/RSN879_LANDERS_LCN260.AT2"),
    "northridge1994_rinaldi": dict(
        file="northridge1994_RinaldiReceivingSta-228.AT2",
        name="Northridge 1994, Rinaldi Receiving Station, 228 deg (PEER NGA format, RSN1063)",
        provenance=("PEER strong-motion database record (RSN 1063 in NGA-West2), Northridge-01 1994-01-17, "
                    "Rinaldi Receiving Sta, component 228; 1991 samples at 0.01 s, high-pass corner 0.05 Hz "
                    "in the header; the file does not say which PEER processing it is; "
                    + _SIMCENTER.format(path="Examples/.archive/ShearBuilding3/peerEvents/Rinaldi228.AT2",
                                        commit=_EEUQ_2) + "; " + _PEER_CITATION)),
    "sanfernando1971_hollywood": _peer(
        "sanfernando1971_LAHollywoodStorFF-090.AT2", "San Fernando 1971, LA Hollywood Storage FF, 90 deg", 68,
        "San Fernando 1971-02-09, LA - Hollywood Stor FF, component 90",
        "Tests/eeuq-0003/templatedir/RSN68_SFERN_PEL090.AT2"),
    "whittier1987_westmoreland": _peer(
        "whittiernarrows1987_LANWestmoreland-000.AT2", "Whittier Narrows 1987, LA N Westmoreland, 0 deg", 638,
        "Whittier Narrows-01 1987-10-01, LA - N Westmoreland, component 0",
        "Examples/eeuq-0010/src/templatedir_SIM/RSN638_WHITTIER.A_A-WST000.AT2"),
    "landers1992_palmsprings": _peer(
        "landers1992_PalmSpringsAirport-090.AT2", "Landers 1992, Palm Springs Airport, 90 deg", 884,
        "Landers 1992-06-28, Palm Springs Airport, component 90",
        "Examples/eeuq-0010/src/templatedir_SIM/RSN884_LANDERS_PSA090.AT2"),
    "lomaprieta1989_apeel10": _peer(
        "lomaprieta1989_APEEL10Skyline-090.AT2", "Loma Prieta 1989, APEEL 10 Skyline, 90 deg", 731,
        "Loma Prieta 1989-10-18, APEEL 10 - Skyline, component 90",
        "Examples/eeuq-0010/src/templatedir_SIM/RSN731_LOMAP_A10090.AT2"),
    "lomaprieta1989_coyotelakedam": _peer(
        "lomaprieta1989_CoyoteLakeDamDownst-285.AT2", "Loma Prieta 1989, Coyote Lake Dam (downstream), 285 deg", 754,
        "Loma Prieta 1989-10-18, Coyote Lake Dam (Downst), component 285",
        "Examples/eeuq-0010/src/templatedir_SIM/RSN754_LOMAP_CLD285.AT2"),
    "superstition1987_plastercity": _peer(
        "superstitionhills1987_PlasterCity-135.AT2", "Superstition Hills 1987, Plaster City, 135 deg", 724,
        "Superstition Hills-02 1987-11-24, Plaster City, component 135",
        "Examples/eeuq-0010/src/templatedir_SIM/RSN724_SUPER.B_B-PLS135.AT2"),
    "whittier1987b_116thst": _peer(
        "whittiernarrows1987_LA116thStSchool-270.AT2",
        "Whittier Narrows 1987 aftershock, LA 116th St School, 270 deg", 711,
        "Whittier Narrows-02 1987-10-04, LA - 116th St School, component 270",
        "Examples/eeuq-0010/src/templatedir_SIM/RSN711_WHITTIER.B_B-116270.AT2"),
    "pointmugu1973_porthueneme": _peer(
        "pointmugu1973_PortHueneme-180.AT2", "Point Mugu 1973, Port Hueneme, 180 deg", 97,
        "Point Mugu 1973-02-21, Port Hueneme, component 180",
        "Examples/eeuq-0010/src/templatedir_SIM/RSN97_PTMUGU_PHN180.AT2"),
    "kocaeli1999_goynuk": _peer(
        "kocaeli1999_Goynuk-000.AT2", "Kocaeli 1999, Goynuk, 0 deg", 1162,
        "Kocaeli (Turkey) 1999-08-17, Goynuk, component 0",
        "Examples/eeuq-0010/src/templatedir_SIM/RSN1162_KOCAELI_GYN000.AT2"),
    "imperialvalley1979_compuertas": _peer(
        "imperialvalley1979_Compuertas-015.AT2", "Imperial Valley 1979, Compuertas, 15 deg", 167,
        "Imperial Valley-06 1979-10-15, Compuertas, component 15",
        "Examples/eeuq-0010/src/templatedir_SIM/RSN167_IMPVALL.H_H-CMP015.AT2"),
    "chichi1999_hwa056": _peer(
        "chichi1999_HWA056-N.AT2", "Chi-Chi 1999, HWA056, N", 1301,
        "Chi-Chi (Taiwan) 1999-09-20, HWA056, component N",
        "Examples/eeuq-0010/src/templatedir_SIM/RSN1301_CHICHI_HWA056-N.AT2"),
}


@functools.lru_cache(maxsize=None)
def _load_packaged(spec_items):
    spec = dict(spec_items)
    resource = importlib.resources.files("cosim").joinpath("data", "ground_motions", spec["file"])
    with importlib.resources.as_file(resource) as file_path:
        motion = read_at2(file_path) if spec["file"].endswith(".AT2") \
            else read_csv(file_path, units="g")
    return dataclasses.replace(motion, name=spec["name"],
                               source=f"{spec['file']} (package data): {spec['provenance']}")


def record(name: str) -> GroundMotion:
    """A shipped PEER record by name (a key of :data:`RECORDS`: ``taft1952``, ``lomaprieta1989``,
    ``chichi1999``, ``northridge1994``), as recorded; immutable and cached. For the benchmark,
    compress and scale it like El Centro: ``record(n).scaled(0.2, pga / record(n).pga_m_per_s2)``.
    """
    if name not in RECORDS:
        raise ValueError(f"record = {name!r}: must be one of {', '.join(map(repr, RECORDS))}")
    return _load_packaged(tuple(RECORDS[name].items()))


def _load_elcentro(source):
    return _load_packaged(tuple(_ELCENTRO[source].items()))


def elcentro(source="chopra") -> GroundMotion:
    """The El Centro 1940 N-S record shipped with the package (DESIGN.md section 6).

    ``source="chopra"``: Chopra's digitisation of the Penzien version (``elcentro_chopra.csv``,
    1560 samples including a leading 0, dt 0.02 s, PGA 0.3188 g). ``source="peer"``: the PEER
    NGA-West2 processing of the same station (RSN 6, ``RSN6_IMPVALL.I_I-ELC180-hor1.AT2``, 5372
    samples, dt 0.01 s, PGA 0.2808 g). ``source="usgs"``: the USGS digitisation
    (``elcentro_NS_usgs.dat``, 5375 samples, dt 0.01 s, PGA 0.3487 g), the version with which
    Dyke et al. (1996) Table 2 is reproduced (``mr-cosim reproduce dyke1996``). The files are package data of ``cosim`` in
    ``data/ground_motions/`` (provenance and licences in the README there). The result is
    immutable and cached. For the default benchmark compress it: ``elcentro().scaled(0.2)``.

    Parameters
    ----------
    source : {"chopra", "peer", "usgs"}
        Which digitisation.

    Returns
    -------
    GroundMotion
    """
    if source not in _ELCENTRO:
        raise ValueError(f"source = {source!r}: must be one of {', '.join(map(repr, _ELCENTRO))}")
    return _load_elcentro(source)


