#pragma once
// Forced into the compilation of Fast DDS-Gen 2.3.0's graspd.cxx (-include): the
// generator writes member definitions outside namespace graspd whose return types
// name the IDL's string bounds unqualified (fixed_string<MAX_NAME_LENGTH>), which
// then do not compile. The bounds are brought into the global scope here.
#include "graspd.h"

using graspd::MAX_FINGER_NAME_LENGTH;
using graspd::MAX_FORMAT_LENGTH;
using graspd::MAX_MESSAGE_LENGTH;
using graspd::MAX_NAME_LENGTH;
using graspd::MAX_PATH_LENGTH;
using graspd::MAX_VERSION_LENGTH;
