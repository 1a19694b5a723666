/*
 * layout.h -- the register tables: name, byte offset and size of every field
 * of fw_state_t and fw_params_t, as the compiler lays them out.  Not part of
 * the ISR (a target build does not need it); used by replay.c and the
 * struct-layout check in tests/test_ctwin.py.
 */
#ifndef FW_LAYOUT_H
#define FW_LAYOUT_H

#include <stdint.h>

#include "fw_types.h"

typedef struct {
    const char *name;
    uint32_t offset; /* offsetof */
    uint32_t size;   /* sizeof the field: 4 (int32_t) or 8 (int64_t) */
} fw_field_t;

/* In declaration order (= STATE_FIELDS / PARAM_FIELDS order). */
extern const fw_field_t fw_state_fields[];
extern const int32_t fw_state_nfields;
extern const fw_field_t fw_params_fields[];
extern const int32_t fw_params_nfields;

uint32_t fw_state_sizeof(void);
uint32_t fw_params_sizeof(void);
/* Field i: 0 and *name, *offset, *size set; -1 if i is out of range. */
int32_t fw_state_field(int32_t i, const char **name, uint32_t *offset, uint32_t *size);
int32_t fw_params_field(int32_t i, const char **name, uint32_t *offset, uint32_t *size);

#endif /* FW_LAYOUT_H */
