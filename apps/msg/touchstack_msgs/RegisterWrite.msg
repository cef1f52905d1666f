# Write one control-table item to one or more servos (ServoBus cmd/write).
# One id: a plain write; several ids: a sync write with one value per id.

string item
uint8[] ids
int64[] values
