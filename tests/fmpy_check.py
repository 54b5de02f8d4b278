"""Independent check of a vbi-exported vehicle FMU with FMPy.

Usage: python fmpy_check.py FMU INPUTS_CSV VBI_OUTPUTS_CSV

1. FMPy's validator must find no problems in the FMU.
2. FMPy simulates the FMU standalone on the inputs (Co-Simulation, one
   communication step per input row); its outputs are compared with vbi's own
   run of the same FMU on the same inputs (`vbi fmu simulate`).
3. FMU state through FMPy: after N steps take the state, run M steps, restore
   it and run the same M steps again — identical outputs; the same through
   serialize / deserialize.

Prints one JSON object with the measured differences; exits 1 on failure.
"""

import json
import sys

import numpy as np
from fmpy import read_model_description, extract, simulate_fmu
from fmpy.fmi3 import FMU3Slave
from fmpy.validation import validate_fmu


def main():
    fmu, inputs_csv, vbi_csv = sys.argv[1:4]
    result = {}
    problems = validate_fmu(fmu)
    result["validation_problems"] = problems

    inputs = np.genfromtxt(inputs_csv, delimiter=",", names=True)
    vbi = np.genfromtxt(vbi_csv, delimiter=",", names=True)
    t = inputs["time"]
    h = float(t[1] - t[0])
    outputs = [n for n in vbi.dtype.names if n != "time"]

    res = simulate_fmu(
        fmu,
        fmi_type="CoSimulation",
        start_time=float(t[0]),
        stop_time=float(t[-1]),
        output_interval=h,
        input=inputs,
        output=outputs,
    )
    n = min(len(res), len(vbi))
    result["rows"] = [int(len(res)), int(len(vbi))]
    worst = 0.0
    for name in outputs:
        a, b = res[name][:n], vbi[name][:n]
        scale = max(np.max(np.abs(b)), 1e-300)
        worst = max(worst, float(np.max(np.abs(a - b)) / scale))
    result["max_relative_difference"] = worst

    # FMU state round trips through FMPy's own calls.
    md = read_model_description(fmu)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    in_names = [n for n in inputs.dtype.names if n != "time"]
    in_vr = [vr[n] for n in in_names]
    out_vr = [vr[n] for n in outputs]
    unzipdir = extract(fmu)
    slave = FMU3Slave(
        guid=md.instantiationToken,
        unzipDirectory=unzipdir,
        modelIdentifier=md.coSimulation.modelIdentifier,
        instanceName="fmpy-state-check",
    )
    slave.instantiate()
    slave.enterInitializationMode(startTime=float(t[0]))
    slave.setFloat64(in_vr, [float(inputs[n][0]) for n in in_names])
    slave.exitInitializationMode()

    def step(k):
        slave.setFloat64(in_vr, [float(inputs[n][k]) for n in in_names])
        slave.doStep(currentCommunicationPoint=float(t[k]), communicationStepSize=h)
        return slave.getFloat64(out_vr)

    n_before, m = len(t) // 3, len(t) // 3
    for k in range(n_before):
        step(k)
    state = slave.getFMUState()
    first = [step(k) for k in range(n_before, n_before + m)]
    slave.setFMUState(state)
    again = [step(k) for k in range(n_before, n_before + m)]
    result["state_restore_max_difference"] = float(np.max(np.abs(np.array(first) - np.array(again))))
    blob = slave.serializeFMUState(state)
    restored = slave.deserializeFMUState(blob)
    slave.setFMUState(restored)
    third = [step(k) for k in range(n_before, n_before + m)]
    result["serialized_state_max_difference"] = float(np.max(np.abs(np.array(first) - np.array(third))))
    result["serialized_state_bytes"] = len(blob)
    slave.freeFMUState(state)
    slave.freeFMUState(restored)
    slave.terminate()
    slave.freeInstance()

    print(json.dumps(result))
    ok = (
        not problems
        and worst <= 1e-12
        and result["state_restore_max_difference"] == 0.0
        and result["serialized_state_max_difference"] == 0.0
    )
    sys.exit(0 if ok else 1)


if __name__ == "__main__":
    main()
