# Checks that the repository's documents cite only what the repository holds (issue 11):
#  1. no file cites the team's notes that are not in the repository (the "SPEC" document, by
#     section sign or by file name);
#  2. every "domain/README.md §N" (or "§N.M", or a list "§N, §M") cited anywhere names a section
#     heading of core/include/rhecs/domain/README.md.
# Usage: cmake -DSOURCE_DIR=<the source tree> -P docs_check.cmake
# The files: `git ls-files` when git is available and SOURCE_DIR is a work tree, else every file
# under core plugins pipelines apps tests, and README.md.
cmake_minimum_required(VERSION 3.22)

if(NOT SOURCE_DIR)
  message(FATAL_ERROR "docs_check.cmake: pass -DSOURCE_DIR=<the source tree>")
endif()

# Built from pieces, so that this file does not cite what it looks for.
set(spec "SPEC")
set(bad_patterns "${spec} §" "${spec}.md")
set(doc_rel "core/include/rhecs/domain/README.md")
set(cite "domain/README.md §")

# --- the files ---------------------------------------------------------------------------------
set(files "")
find_program(GIT_EXECUTABLE git)
if(GIT_EXECUTABLE)
  execute_process(COMMAND "${GIT_EXECUTABLE}" -c core.quotepath=off ls-files
                  WORKING_DIRECTORY "${SOURCE_DIR}" RESULT_VARIABLE git_rc OUTPUT_VARIABLE git_out ERROR_QUIET)
  if(git_rc EQUAL 0 AND NOT git_out STREQUAL "")
    string(REPLACE "\n" ";" files "${git_out}")
  endif()
endif()
if(files STREQUAL "")
  file(GLOB_RECURSE files RELATIVE "${SOURCE_DIR}" "${SOURCE_DIR}/core/*" "${SOURCE_DIR}/plugins/*"
       "${SOURCE_DIR}/pipelines/*" "${SOURCE_DIR}/apps/*" "${SOURCE_DIR}/tests/*")
  list(APPEND files README.md)
endif()
list(APPEND files "${doc_rel}")  # checked even before it is committed
list(REMOVE_DUPLICATES files)

# --- the sections of the models document -------------------------------------------------------
set(sections "")
if(NOT EXISTS "${SOURCE_DIR}/${doc_rel}")
  message(FATAL_ERROR "docs_check: ${doc_rel} is missing")
endif()
file(READ "${SOURCE_DIR}/${doc_rel}" doc)
string(REGEX MATCHALL "(^|\n)#+ §[0-9]+(\\.[0-9]+)*" headings "${doc}")
foreach(h IN LISTS headings)
  string(REGEX MATCH "§([0-9]+(\\.[0-9]+)*)$" _ "${h}")
  list(APPEND sections "${CMAKE_MATCH_1}")
endforeach()

# --- the search --------------------------------------------------------------------------------
# Sets `out_var` to "file:line: text" for every line of `content` that holds `needle`.
function(find_lines content needle file out_var)
  set(found "")
  set(rest "${content}")
  set(line 1)
  while(TRUE)
    string(FIND "${rest}" "${needle}" pos)
    if(pos EQUAL -1)
      break()
    endif()
    string(SUBSTRING "${rest}" 0 ${pos} before)
    string(REGEX MATCHALL "\n" newlines "${before}")
    list(LENGTH newlines n)
    math(EXPR line "${line} + ${n}")
    # The whole line: from the last newline before the match to the next one after it.
    string(FIND "${before}" "\n" line_start REVERSE)
    math(EXPR line_start "${line_start} + 1")
    string(SUBSTRING "${rest}" ${pos} -1 from_match)
    string(FIND "${from_match}" "\n" to_end)
    if(to_end EQUAL -1)
      string(LENGTH "${from_match}" to_end)
      set(rest "")
    else()
      math(EXPR next "${to_end} + 1")
      string(SUBSTRING "${from_match}" ${next} -1 rest)
    endif()
    string(SUBSTRING "${before}" ${line_start} -1 head)
    string(SUBSTRING "${from_match}" 0 ${to_end} tail)
    set(text "${head}${tail}")
    string(STRIP "${text}" text)
    # Kept out of the list's way (a ";" splits an element, an unbalanced "[" joins two); put back
    # by say().
    string(REPLACE ";" "<SEMICOLON>" text "${text}")
    string(REPLACE "[" "<LBRACKET>" text "${text}")
    string(REPLACE "]" "<RBRACKET>" text "${text}")
    list(APPEND found "${file}:${line}: ${text}")
    math(EXPR line "${line} + 1")
  endwhile()
  set(${out_var} "${found}" PARENT_SCOPE)
endfunction()

function(say line)
  string(REPLACE "<SEMICOLON>" ";" line "${line}")
  string(REPLACE "<LBRACKET>" "[" line "${line}")
  string(REPLACE "<RBRACKET>" "]" line "${line}")
  message("${line}")
endfunction()

set(offences "")
set(dangling "")
set(citations 0)
foreach(rel IN LISTS files)
  set(path "${SOURCE_DIR}/${rel}")
  if(rel STREQUAL "" OR NOT EXISTS "${path}" OR IS_DIRECTORY "${path}")
    continue()
  endif()
  file(SIZE "${path}" size)
  if(size GREATER 4000000)
    continue()  # not a document
  endif()
  file(READ "${path}" content)
  foreach(p IN LISTS bad_patterns)
    string(FIND "${content}" "${p}" any)
    if(NOT any EQUAL -1)
      find_lines("${content}" "${p}" "${rel}" hits)
      list(APPEND offences ${hits})
    endif()
  endforeach()
  string(FIND "${content}" "${cite}" any)
  if(NOT any EQUAL -1)
    find_lines("${content}" "${cite}" "${rel}" cite_lines)
    foreach(l IN LISTS cite_lines)
      string(REGEX MATCH "^[^:]*:[0-9]+" where "${l}")
      # Every citation: "domain/README.md §N", optionally followed by ", §M" or " and §M".
      string(REGEX MATCHALL "domain/README\\.md §[0-9]+(\\.[0-9]+)*((, | and |, and )§[0-9]+(\\.[0-9]+)*)*" cited "${l}")
      foreach(c IN LISTS cited)
        string(REGEX MATCHALL "§[0-9]+(\\.[0-9]+)*" numbers "${c}")
        foreach(num IN LISTS numbers)
          string(SUBSTRING "${num}" 2 -1 num)  # "§" is two bytes in UTF-8
          math(EXPR citations "${citations} + 1")
          list(FIND sections "${num}" at)
          if(at EQUAL -1)
            list(APPEND dangling "${where}: cites domain/README.md §${num}, which has no such section heading")
          endif()
        endforeach()
      endforeach()
    endforeach()
  endif()
endforeach()

list(REMOVE_DUPLICATES offences)
list(REMOVE_DUPLICATES dangling)
list(LENGTH files n_files)
list(LENGTH sections n_sections)
message(STATUS "docs_check: ${n_files} files, ${n_sections} sections in ${doc_rel}, ${citations} citations of it")
foreach(o IN LISTS offences)
  say("${o}")
endforeach()
foreach(d IN LISTS dangling)
  say("${d}")
endforeach()
list(LENGTH offences n_off)
list(LENGTH dangling n_dang)
if(n_off GREATER 0 OR n_dang GREATER 0)
  message(FATAL_ERROR "docs_check: ${n_off} line(s) cite a document that is not in the repository (cite the paper's "
                      "equation/section numbers and domain/README.md §N instead); ${n_dang} citation(s) of "
                      "domain/README.md name a section it does not have")
endif()
