"""A format 2 plan (welding) as a standalone PDL2 program running the arc sequence.

The program does what the resident `pbd_lib` does for a version 2 stream, with the very
same routines: their text is taken from the resident program (`pdl2/pbd_lib.pdl`, shipped
as package data), so the two cannot drift. What the stream would carry goes in as
literals: each move as its MOVE record values (`ru_mv`, `ru_mv_how`: integer um, mdeg, um/s), the seam
table as the SEAM record values and the cell's wiring as the ARC SETUP values (from the
wiring file given to `pbdcell pdl2 emit --weld-wiring`, else the shipped one).

A fault (no ignition, arc lost beyond the restarts, a target out of reach) ends the
program with arc and gas off; `vi_fault` holds the error code (docs/plan-records.md) and
`vi_fault_seam` the seam, for the pendant. Format 2 programs are one file (page routines
inside it): splitting them into files is not done (EmitError beyond `max_lines_per_file`).
"""
from __future__ import annotations

import re
from importlib import resources

from pbdcell.pdl2.emit import EmitError, EmitOptions, _pos, check_program_name, comment
from pbdcell.robot.plan_records import RecordError, move_record, seam_numbers, seam_record
from pbdcell.welding.wiring import WeldWiring, load_wiring

# The resident routines of the arc process, in an order where each is defined before use.
ROUTINES = ("ru_pos", "ru_arc_drop", "ru_group_out", "ru_select", "ru_arc_start", "ru_arc_end", "ru_transfer",
            "ru_weld_to", "ru_restart", "ru_move_v2", "ru_moved")
CONSTS = ("ki_joint = 1", "ki_linear = 2", "ki_circular = 3", "ke_reach = 5", "ke_malformed = 2",
          "ke_no_ignition = 12", "ke_arc_lost = 13", "ki_c_loss = 4", "ki_c_hold = 5", "ki_poll_ms = 10",
          "ki_reignite_ms = 200", "ki_hist = 8")
VARS = ("vi_mv : ARRAY[21] OF INTEGER NOSAVE", "vi_seams : ARRAY[{n}, 20] OF INTEGER NOSAVE",
        "vi_version, vi_n_seams, vi_last_done : INTEGER NOSAVE",
        "vi_gas_dout, vi_arc_dout, vi_arc_din : INTEGER NOSAVE",
        "vi_job_dout, vi_job_bits, vi_seam_dout, vi_seam_bits, vi_wfs_aout, vi_volts_aout : INTEGER NOSAVE",
        "vi_ign_timeout_ms, vi_ign_tries, vi_overlap_um, vi_restarts_max : INTEGER NOSAVE",
        "vb_arc, vb_lost : BOOLEAN NOSAVE", "vi_arc_seam, vi_restarts : INTEGER NOSAVE",
        "vr_from : ARRAY[3] OF REAL NOSAVE", "vr_hist : ARRAY[8, 3] OF REAL NOSAVE", "vi_hist_n : INTEGER NOSAVE",
        "vr_back : ARRAY[10, 3] OF REAL NOSAVE",
        "-- A standalone program never resumes a halted run: no seam is left open, no restart is a resume.",
        "vi_open_seam : INTEGER (0) NOSAVE", "vi_resume : INTEGER (0) NOSAVE",
        "-- The fault that ended the program (0: none) and its seam, for the pendant.",
        "vi_fault, vi_fault_seam : INTEGER NOSAVE")
SETUP_NAMES = ("vi_gas_dout", "vi_arc_dout", "vi_arc_din", "vi_job_dout", "vi_job_bits", "vi_seam_dout",
               "vi_seam_bits", "vi_wfs_aout", "vi_volts_aout", "vi_ign_timeout_ms", "vi_ign_tries", "vi_overlap_um",
               "vi_restarts_max")


def resident_routines(names=ROUTINES) -> str:
    """The text of the named routines of pdl2/pbd_lib.pdl, each with its comment block."""
    text = (resources.files("pbdcell") / "data" / "pdl2" / "pbd_lib.pdl").read_text(encoding="ascii")
    out = []
    for name in names:
        match = re.search(rf"((?:^--[^\n]*\n)*)^ROUTINE {name}\b.*?^END {name}\n", text, re.M | re.S)
        if match is None:
            raise EmitError(f"the resident pbd_lib has no routine {name}: the emitter and pdl2/ disagree")
        out.append(match.group(0))
    return "\n".join(out)


def _go_routine() -> list[str]:
    return ["-- Run the move set by ru_mv, with the arc process; FALSE (arc and gas off, vi_fault set) on a fault.",
            "ROUTINE ru_go(ai_next_process, ai_next_seam : INTEGER) : BOOLEAN",
            "VAR", "  lp_to : POSITION", "  lb_in : BOOLEAN", "  li_code : INTEGER", "BEGIN",
            "  lp_to := ru_pos(4)", "  POS_IN_RANGE(lp_to, lb_in)", "  li_code := ke_reach", "  IF lb_in THEN",
            "    li_code := ru_move_v2(ai_next_process, ai_next_seam, lp_to)", "  ENDIF", "  IF li_code <> 0 THEN",
            "    ru_arc_drop", "    vi_fault := li_code", "    vi_fault_seam := vi_mv[16]", "    RETURN(FALSE)",
            "  ENDIF", "  ru_moved", "  RETURN(TRUE)", "END ru_go", "",
            "-- One move as its MOVE record values (um, mdeg, um/s; docs/plan-records.md), in two calls:",
            "-- where it goes, then how (via point, speed, blend, process flag, seam).",
            "ROUTINE ru_mv(ai_seq, ai_type, ai_x, ai_y, ai_z, ai_a, ai_e, ai_r : INTEGER)",
            "BEGIN", *(f"  vi_mv[{i}] := {n}" for i, n in enumerate(
                ("2", "ai_seq", "ai_type", "ai_x", "ai_y", "ai_z", "ai_a", "ai_e", "ai_r"), start=1)),
            "END ru_mv", "",
            "ROUTINE ru_mv_how(ai_vx, ai_vy, ai_vz, ai_spd, ai_blend, ai_process, ai_seam : INTEGER)",
            "BEGIN", *(f"  vi_mv[{i}] := {n}" for i, n in enumerate(
                ("ai_vx", "ai_vy", "ai_vz", "ai_spd", "ai_blend", "ai_process", "ai_seam"), start=10)),
            "END ru_mv_how", ""]


def emit_weld_program(plan: dict, options: EmitOptions = EmitOptions(), wiring: WeldWiring | None = None) -> dict:
    """File name -> PDL2 text of the standalone arc-welding program for a (checked) format 3 plan
    with welding data (`emit_program` upgrades older ones)."""
    name = check_program_name(options.name)
    wiring = wiring or load_wiring()
    numbers = seam_numbers(plan)
    by_id = {seam.get("id"): seam for seam in plan.get("seams") or []}
    moves = plan["moves"]
    try:
        table = [seam_record(number, by_id[seam_id], plan.get("schedules")).values()
                 for seam_id, number in numbers.items()]
        records = [move_record(i + 1, move, numbers.get(move.get("seam"), 0)) for i, move in enumerate(moves)]
    except (RecordError, KeyError) as error:
        raise EmitError(f"the plan's welds cannot be written: {error}") from None
    if not table:
        raise EmitError("the plan welds no seam")
    setup = wiring.arc_setup().values()[2:]
    lines = [f"PROGRAM {name} &PA, HOLD, PROG_ARM = 1",
             f"-- Generated by pbdcell pdl2 emit: {len(moves)} moves, {len(table)} seams, the arc sequence of pbd_lib.",
             "-- Units: POS in mm and degrees (ZYZ), records in um, mdeg, um/s; positions in $UFRAME, TCP $TOOL.",
             "CONST", *(f"  {c}" for c in CONSTS), "VAR", *(f"  {v.format(n=len(table))}" for v in VARS),
             "", resident_routines(), *_go_routine(),
             "-- The cell's wiring (ARC SETUP values) and the seam table (SEAM record values).", "ROUTINE ru_table",
             "BEGIN", *(f"  {var} := {value}" for var, value in zip(SETUP_NAMES, setup))]
    for row in table:
        seam_id = next(s for s, n in numbers.items() if n == row[1])
        lines.append(f"  -- seam {row[1]}: {comment(seam_id)}")
        lines += [f"  vi_seams[{row[1]}, {k}] := {value}" for k, value in enumerate(row, start=1)]
    lines += ["END ru_table", ""]
    pages = [(start, min(start + options.moves_per_page, len(moves))) for start in range(0, len(moves),
                                                                                        options.moves_per_page)]
    for page, (first, last) in enumerate(pages, start=1):
        lines += [f"ROUTINE {name}_p{page} : BOOLEAN", "BEGIN"]
        for index in range(first, last):
            record = records[index]
            following = records[index + 1] if index + 1 < len(records) else None
            values = [str(v) for v in record.values()[1:]]
            lines += [f"  -- move {index}" + (f", seam {comment(moves[index]['seam'])}"
                                              if moves[index].get("seam") is not None else ""),
                      f"  ru_mv({', '.join(values[:8])})", f"  ru_mv_how({', '.join(values[8:])})",
                      f"  IF NOT ru_go({following.process if following else 0}, {following.seam if following else 0})"
                      " THEN", "    RETURN(FALSE)", "  ENDIF"]
        lines += ["  RETURN(TRUE)", f"END {name}_p{page}", ""]
    lines += ["BEGIN", *_setup(options), "  ru_table", "  vi_version := 2", f"  vi_n_seams := {len(table)}",
              "  vi_fault := 0", "  vi_fault_seam := 0", "  vb_arc := FALSE", "  vb_lost := FALSE",
              "  vi_arc_seam := 0", "  vi_hist_n := 0", "  vi_last_done := 0",
              "  $DOUT[vi_arc_dout] := FALSE", "  $DOUT[vi_gas_dout] := FALSE",
              "  -- Arc loss on a weld move: torch output low and the arm stopped at this interpolation step.",
              "  CONDITION[ki_c_loss] :", "    WHEN $DIN[vi_arc_din]- DO", "      $DOUT[vi_arc_dout] := FALSE",
              "      vb_lost := TRUE", "      CANCEL ALL", "  ENDCONDITION",
              "  -- HOLD while the arc burns (enabled from arc established to arc off): the same, at once.",
              "  CONDITION[ki_c_hold] :", "    WHEN HOLD DO", "      $DOUT[vi_arc_dout] := FALSE",
              "      vb_lost := TRUE", "      CANCEL ALL", "  ENDCONDITION",
              "  lp_here := ARM_POS(1)", "  vr_from[1] := lp_here.X", "  vr_from[2] := lp_here.Y",
              "  vr_from[3] := lp_here.Z"]
    lines += [f"  lb_ok := {name}_p1"] + [f"  IF lb_ok THEN\n    lb_ok := {name}_p{page}\n  ENDIF"
                                          for page in range(2, len(pages) + 1)]
    lines += ["  ru_arc_drop", f"END {name}", ""]
    # the main body's locals are program variables in PDL2
    var_at = lines.index("VAR") + 1
    lines[var_at:var_at] = ["  lp_here : POSITION NOSAVE", "  lb_ok : BOOLEAN NOSAVE"]
    text = "\n".join(lines)
    if text.count("\n") + 1 > options.max_lines_per_file:
        raise EmitError(f"the welding program has {text.count(chr(10)) + 1} lines, more than max_lines_per_file "
                        f"{options.max_lines_per_file}; format 2 programs are not split into files")
    return {f"{name}.pdl": text}


def _setup(options: EmitOptions) -> list[str]:
    lines = []
    if options.user_frame_in_base is not None:
        lines.append(f"  $UFRAME := {_pos(options.user_frame_in_base[:3], options.user_frame_in_base[3:])}")
    if options.tool_in_flange is not None:
        lines.append(f"  $TOOL := {_pos(options.tool_in_flange[:3], options.tool_in_flange[3:])}")
    return lines + ["  $SPD_OPT := SPD_LIN", "  $ORNT_TYPE := RS_WORLD", "  $FLY_TYPE := FLY_CART",
                    "  $FLY_TRAJ := FLY_TOL", "  $TERM_TYPE := FINE", "  $CNFG_CARE := FALSE", "  $TURN_CARE := TRUE"]
