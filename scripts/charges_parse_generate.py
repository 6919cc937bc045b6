#!/usr/bin/python3
"""Writes src/charges_parse.inc, molmra's compiled-in table of PARSE partial charges.

Run once (the output is committed; molmra does not need pdb2pqr at run time):

    /usr/bin/python3 scripts/charges_parse_generate.py > src/charges_parse.inc

It needs the Debian package pdb2pqr (3.5.2 in Debian 12; BSD-3-Clause), whose Python modules
read the PARSE force field (dat/PARSE.DAT, Sitkoff, Sharp & Honig, J. Phys. Chem. 98, 1978,
1994), the PDB-name mapping (dat/PARSE.names) and the amino-acid topology (dat/AA.xml,
dat/PATCHES.xml). For every residue form pdb2pqr uses (the 20 amino acids, their protonation
states, the N- and C-terminal forms, charged and neutral), each atom's charge is looked up
exactly as pdb2pqr's Biomolecule.apply_force_field does (Forcefield.get_params on the residue's
force-field name); the table stores every heavy atom with its own charge and the heavy atom
nearer to CA it is bonded to, and every hydrogen with its charge and the heavy atom it is
bonded to, so that molmra can fold a missing hydrogen's charge onto its heavy atom. The
alternative names of AA.xml and PATCHES.xml (1HB, HN, OT1, ...) are stored as aliases. Caps
ACE and NME are taken from PARSE.DAT directly (pdb2pqr's topology has no entry for them), and
so is the neutral N-terminal proline (PARSE's PRN; pdb2pqr 3.5.2 maps it onto the neutral
backbone BKN, which leaves it at +0.28 e), and N and CA of the neutral C-terminal proline
(from PARSE's PRO: pdb2pqr's BKC backbone leaves it at -0.12 e). Every residue form is
checked to sum to an integer charge.
"""
import collections
import sys

from pdb2pqr import forcefield, io

BASES = ["ALA", "ARG", "ASN", "ASP", "CYS", "GLN", "GLU", "GLY", "HID", "HIE", "HIP", "ILE",
         "LEU", "LYS", "MET", "PHE", "PRO", "SER", "THR", "TRP", "TYR", "VAL",
         "ASH", "GLH", "LYN", "AR0", "CYX", "CYM", "TYM"]
VARIANTS = ["", "N", "C", "NEUTRAL-N", "NEUTRAL-C"]
# pdb2pqr's topology lists both carboxyl protons of ASH and GLH (it keeps the one its
# optimisation places); PARSE parameterises the one on OD2 / OE2.
DROP = {"ASH": {"HD1"}, "GLH": {"HE1"}}


def parents(res):
    """Heavy-atom parent of each heavy atom: breadth-first from CA over heavy-atom bonds."""
    heavy = {n for n, a in res.map.items() if not a.is_hydrogen and n not in ("N+1", "C-1")}
    par = {"CA": ""}
    queue = collections.deque(["CA"])
    while queue:
        a = queue.popleft()
        for b in res.map[a].bonds:
            if b in heavy and b not in par:
                par[b] = a
                queue.append(b)
    missing = heavy - set(par)
    if missing:
        sys.exit("%s: heavy atoms %s not connected to CA" % (res.name, missing))
    return par


def main():
    d = io.get_definitions()
    ff = forcefield.Forcefield("parse", d, None)
    pdat = {}
    for line in open(io.test_dat_file("parse"), encoding="utf-8"):
        w = line.split()
        if len(w) >= 4 and not line.startswith("#"):
            pdat[(w[0], w[1])] = float(w[2])
    rows, aliases = [], []
    terminal_aliases = {}
    for base in BASES:
        base_rows = {}
        for v in VARIANTS:
            name = v + base
            res = d.map[name]
            par = parents(res)
            total = 0.0
            form = []
            for an, a in res.map.items():
                if an in ("N+1", "C-1") or an in DROP.get(base, ()):
                    continue
                q, _ = ff.get_params(name, an)
                if name == "NEUTRAL-NPRO":
                    # pdb2pqr's names map this form onto BKN (net +0.28 e); PARSE has PRN for
                    # it: one amide proton (H, PARSE HN) on N.
                    if an in ("H2", "H3"):
                        continue
                    q = pdat[("PRN", "HN" if an == "H" else an)] if not a.is_hydrogen or \
                        an == "H" else 0.0
                elif name == "NEUTRAL-CPRO" and an in ("N", "CA"):
                    # pdb2pqr takes these from the neutral backbone BKC, whose N assumes an
                    # amide proton (net -0.12 e); PARSE's proline N and CA keep it neutral.
                    q = pdat[("PRO", an)]
                if q is None:
                    if not a.is_hydrogen:
                        sys.exit("%s %s: no PARSE charge" % (name, an))
                    continue  # a hydrogen this PARSE form does not have (NPRO H3)
                link = a.bonds[0] if a.is_hydrogen else par[an]
                form.append((an, q, link, a.is_hydrogen))
                total += q
            if abs(total - round(total)) > 1e-9:
                sys.exit("%s: net charge %.4f is not an integer" % (name, total))
            if v == "":
                base_rows = {r[0]: r for r in form}
                rows += [(name,) + r for r in form]
                for alt, canon in sorted(res.altnames.items()):
                    if alt != canon and canon in base_rows:
                        aliases.append((base, alt, canon))
            else:
                # A terminal form only adds atoms to its base form or changes them.
                names = {r[0] for r in form}
                if set(base_rows) - names:
                    sys.exit("%s lacks atoms of %s: %s" % (name, base, set(base_rows) - names))
                rows += [(name,) + r for r in form if base_rows.get(r[0]) != r]
                base_alt = d.map[base].altnames
                for alt, canon in res.altnames.items():
                    if alt != canon and alt not in base_alt and canon in names:
                        terminal_aliases.setdefault(alt, canon)
    aliases += [("*", alt, canon) for alt, canon in sorted(terminal_aliases.items())]
    # Caps, from PARSE.DAT (ACE: residue ACE, atom CA is PDB CH3; NME: residue N-M).
    caps = [("ACE", "CH3", ("ACE", "CA"), "", False), ("ACE", "C", ("ACE", "C"), "CH3", False),
            ("ACE", "O", ("ACE", "O"), "C", False), ("ACE", "HH31", ("ACE", "HA1"), "CH3", True),
            ("ACE", "HH32", ("ACE", "HA2"), "CH3", True),
            ("ACE", "HH33", ("ACE", "HA3"), "CH3", True),
            ("NME", "N", ("N-M", "N"), "CH3", False), ("NME", "CH3", ("N-M", "CA"), "", False),
            ("NME", "H", ("N-M", "H1"), "N", True), ("NME", "HH31", ("N-M", "HA1"), "CH3", True),
            ("NME", "HH32", ("N-M", "HA2"), "CH3", True),
            ("NME", "HH33", ("N-M", "HA3"), "CH3", True)]
    for res, an, key, link, is_h in caps:
        rows.append((res, an, pdat[key], link, is_h))

    out = sys.stdout
    out.write("""\
// PARSE partial charges of the amino acids, generated by scripts/charges_parse_generate.py from
// the PARSE force field as distributed with pdb2pqr 3.5.2 (Debian 12 package pdb2pqr,
// /usr/lib/python3/dist-packages/pdb2pqr/dat/PARSE.DAT, PARSE.names, AA.xml, PATCHES.xml).
// Do not edit: rerun the script.
//
// Parameters: D. Sitkoff, K. A. Sharp, B. Honig, "Accurate calculation of hydration free
// energies using macroscopic solvent models", J. Phys. Chem. 98, 1978-1988 (1994).
// pdb2pqr data files: Copyright (c) 2002-2020 Jens Erik Nielsen (University College Dublin),
// Nathan A. Baker (Battelle Memorial Institute), Paul Czodrowski & Gerhard Klebe (University
// of Marburg); BSD-3-Clause license: redistribution and use in source and binary forms, with
// or without modification, are permitted provided that the copyright notice, this list of
// conditions and the following disclaimer are retained (see /usr/share/doc/pdb2pqr/copyright
// for the full text, including the disclaimer of warranties).
//
// Residue names are pdb2pqr's force-field names: a base form (ALA ... VAL, HID HIE HIP for
// the histidine tautomers, ASH GLH LYN AR0 CYX CYM TYM for the other protonation states),
// prefixed N or C for the charged termini and NEUTRAL-N or NEUTRAL-C for neutral ones; and the
// caps ACE and NME. Each row: residue, atom (PDB v3 name), charge in e, and the heavy atom it
// is bonded to (for a hydrogen) or its parent on the way to CA (for a heavy atom; "" for CA
// or a cap's methyl). Every residue's charges sum to an integer. A terminal form lists only
// the atoms it adds to its base form or whose charge or bond differs (the rest are the base
// form's; no form lacks an atom of its base form).
// Aliases: alternative atom names of pdb2pqr's topology (old PDB names such as 1HB, CHARMM's
// OT1), per base residue, or "*" for those of the terminal patches.
//
// Included by src/electrostatics.cpp, which defines ParseAtom and ParseAlias.
// clang-format off
constexpr ParseAtom kParseAtoms[] = {
""")
    for name, an, q, link, is_h in rows:
        out.write('    {"%s", "%s", %.3f, "%s", %s},\n' %
                  (name, an, q + 0.0 if q != 0 else 0.0, link, "true" if is_h else "false"))
    out.write("""};

constexpr ParseAlias kParseAliases[] = {
""")
    for name, alt, canon in aliases:
        out.write('    {"%s", "%s", "%s"},\n' % (name, alt, canon))
    out.write("""};
// clang-format on
""")


if __name__ == "__main__":
    main()
