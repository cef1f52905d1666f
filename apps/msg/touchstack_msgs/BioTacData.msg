# One sample frame of one BioTac, after biotac_sensors/BioTacData (serial, position, raw tdc/tac/pdc/pac/electrodes)
# with the per-sample timing of biotac_sensors/BioTacTime folded in and physical units beside the raw counts.
# Raw values are the sensor's 12-bit counts; -1 marks a missing sample (parity error, silent sensor), NaN marks it in
# the physical arrays. Missing samples are never decoded as data.

string bt_serial
# index of the sensor on its SPI bus (biotac_sensors: bt_position)
uint16 bt_position

int32 tdc_data
int32 tac_data
int32 pdc_data
int32[] pac_data
int32[] electrode_data

# physical values: DC pressure (Pa), AC pressure samples (Pa), DC temperature (degC), AC temperature (degC/s),
# electrode impedances (ohm)
float64 pdc_pa
float64[] pac_pa
float64 tdc_c
float64 tac_c_s
float64[] electrodes_ohm

# device time of each pac sample relative to header.stamp (ns); same length as pac_data
int64[] pac_time_offset_ns

# samples of this frame that were missing
uint32 missing
