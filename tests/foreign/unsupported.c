/*
 * The FMI functions a sampled controller does not implement: FMU states, directional derivatives, the
 * interfaces other than co-simulation, the types it has no variables of.  The standard has an FMU export
 * every function and refuse what its modelDescription does not declare; each of these refuses its call with
 * the status Error (3 in FMI 2.0 and 3.0).  They are declared without their arguments, which a refusal
 * never reads, so that one line serves each (compiled without the FMI headers, whose prototypes they skip).
 */
#include <stddef.h>

#define REFUSE(name) int name(void) { return 3; }

#ifdef FMI3
void *fmi3InstantiateModelExchange(void) { return NULL; }
void *fmi3InstantiateScheduledExecution(void) { return NULL; }
REFUSE(fmi3ActivateModelPartition) REFUSE(fmi3CompletedIntegratorStep) REFUSE(fmi3DeserializeFMUState)
REFUSE(fmi3EnterConfigurationMode) REFUSE(fmi3EnterContinuousTimeMode) REFUSE(fmi3EnterEventMode)
REFUSE(fmi3EnterStepMode) REFUSE(fmi3EvaluateDiscreteStates) REFUSE(fmi3ExitConfigurationMode)
REFUSE(fmi3FreeFMUState) REFUSE(fmi3GetAdjointDerivative) REFUSE(fmi3GetBinary) REFUSE(fmi3GetBoolean)
REFUSE(fmi3GetClock) REFUSE(fmi3GetContinuousStateDerivatives) REFUSE(fmi3GetContinuousStates)
REFUSE(fmi3GetDirectionalDerivative) REFUSE(fmi3GetEventIndicators) REFUSE(fmi3GetFMUState)
REFUSE(fmi3GetFloat32) REFUSE(fmi3GetInt16) REFUSE(fmi3GetInt64) REFUSE(fmi3GetInt8) REFUSE(fmi3GetIntervalDecimal)
REFUSE(fmi3GetIntervalFraction) REFUSE(fmi3GetNominalsOfContinuousStates) REFUSE(fmi3GetNumberOfContinuousStates)
REFUSE(fmi3GetNumberOfEventIndicators) REFUSE(fmi3GetNumberOfVariableDependencies) REFUSE(fmi3GetOutputDerivatives)
REFUSE(fmi3GetShiftDecimal) REFUSE(fmi3GetShiftFraction) REFUSE(fmi3GetString) REFUSE(fmi3GetUInt16)
REFUSE(fmi3GetUInt32) REFUSE(fmi3GetUInt64) REFUSE(fmi3GetUInt8) REFUSE(fmi3GetVariableDependencies)
REFUSE(fmi3SerializeFMUState) REFUSE(fmi3SerializedFMUStateSize) REFUSE(fmi3SetBinary) REFUSE(fmi3SetClock)
REFUSE(fmi3SetContinuousStates) REFUSE(fmi3SetFMUState) REFUSE(fmi3SetFloat32) REFUSE(fmi3SetInt16)
REFUSE(fmi3SetInt8) REFUSE(fmi3SetIntervalDecimal) REFUSE(fmi3SetIntervalFraction) REFUSE(fmi3SetShiftDecimal)
REFUSE(fmi3SetShiftFraction) REFUSE(fmi3SetTime) REFUSE(fmi3SetUInt16) REFUSE(fmi3SetUInt32) REFUSE(fmi3SetUInt64)
REFUSE(fmi3SetUInt8) REFUSE(fmi3UpdateDiscreteStates)
#else
REFUSE(fmi2DeSerializeFMUstate) REFUSE(fmi2FreeFMUstate) REFUSE(fmi2GetBooleanStatus)
REFUSE(fmi2GetDirectionalDerivative) REFUSE(fmi2GetFMUstate) REFUSE(fmi2GetIntegerStatus)
REFUSE(fmi2GetRealOutputDerivatives) REFUSE(fmi2GetRealStatus) REFUSE(fmi2GetStatus) REFUSE(fmi2GetStringStatus)
REFUSE(fmi2SerializeFMUstate) REFUSE(fmi2SerializedFMUstateSize) REFUSE(fmi2SetFMUstate)
REFUSE(fmi2SetRealInputDerivatives)
#endif
